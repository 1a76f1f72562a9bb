//! The shared token both sides present (`authorization: Bearer <token>`): where it comes from.

use std::path::{Path, PathBuf};

/// Why no token could be had.
#[derive(Debug, thiserror::Error)]
pub enum TokenError {
    /// Neither a value nor a file was given.
    #[error("a shared token is required: --token, CURSUS_TOKEN or --token-file")]
    Missing,
    /// The token file cannot be read.
    #[error("cannot read token file {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// The token: `value` (flag or environment) if given, else the trimmed content of `file`.
pub fn resolve_token(value: Option<String>, file: Option<&Path>) -> Result<String, TokenError> {
    match (value, file) {
        (Some(token), _) => Ok(token),
        (None, Some(path)) => std::fs::read_to_string(path)
            .map(|text| text.trim().to_string())
            .map_err(|source| TokenError::Read {
                path: path.to_path_buf(),
                source,
            }),
        (None, None) => Err(TokenError::Missing),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_wins_then_file_then_missing() {
        let dir = std::env::temp_dir().join(format!("cursus-token-{}", std::process::id()));
        std::fs::write(&dir, "  secret\n").unwrap();
        assert_eq!(
            resolve_token(Some("flag".into()), Some(&dir)).unwrap(),
            "flag"
        );
        assert_eq!(resolve_token(None, Some(&dir)).unwrap(), "secret");
        std::fs::remove_file(&dir).unwrap();
        let error = resolve_token(None, Some(&dir)).unwrap_err();
        assert!(matches!(error, TokenError::Read { .. }));
        assert!(
            error
                .to_string()
                .starts_with(&format!("cannot read token file {}: ", dir.display())),
            "{error}"
        );
        assert!(matches!(
            resolve_token(None, None),
            Err(TokenError::Missing)
        ));
    }
}
