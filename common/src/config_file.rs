//! The configuration files of every command (`cursus run`, `coordinator`, `worker`, …): TOML with
//! `deny_unknown_fields` shapes and a `version = 1` line, read by one trait ([`ConfigFile`]) with one error type,
//! so that every command reports a bad file the same way (the file, then what is wrong).

use std::path::{Path, PathBuf};
use std::time::Duration;

/// The version of the configuration file format this build reads.
pub const CONFIG_FILE_VERSION: u32 = 1;

/// Why a configuration file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigFileError {
    /// The file cannot be read.
    #[error("cannot read configuration file {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not valid TOML of the expected shape.
    #[error("configuration file {path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message (names the field and its line).
        message: String,
    },
    /// The `version` line is missing or names another version.
    #[error("version: {path}: {reason}")]
    Version {
        /// The file.
        path: PathBuf,
        /// What was found instead of `version = 1`.
        reason: String,
    },
}

/// The contents of one command's configuration file: TOML of this shape (`deny_unknown_fields`)
/// whose `version` field must be [`CONFIG_FILE_VERSION`]. Every command reads its file with the
/// provided [`from_file`](ConfigFile::from_file); an options struct only says where its version is.
pub trait ConfigFile: serde::de::DeserializeOwned {
    /// The file's `version` field, if it has one.
    fn version(&self) -> Option<u32>;

    /// Reads the TOML file `path`.
    fn from_file(path: &Path) -> Result<Self, ConfigFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigFileError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(path, &text)
    }

    /// Parses TOML `text`, the contents of the file `path` (named in errors), as
    /// [`from_file`](ConfigFile::from_file) does: [`options_struct!`](crate::options_struct)
    /// implements it as [`from_toml`], in the crate that declares the options, so that their TOML
    /// parser is compiled there once and not again in every crate that reads the file.
    fn from_toml(path: &Path, text: &str) -> Result<Self, ConfigFileError>;
}

/// [`ConfigFile::from_toml`]: the TOML of `text` (the file `path`, named in errors) as a `T`,
/// whose `version` must be [`CONFIG_FILE_VERSION`].
pub fn from_toml<T: ConfigFile>(path: &Path, text: &str) -> Result<T, ConfigFileError> {
    let options: T = toml::from_str(text).map_err(|source| ConfigFileError::Parse {
        path: path.to_path_buf(),
        message: source.to_string(),
    })?;
    let reason = match options.version() {
        Some(CONFIG_FILE_VERSION) => return Ok(options),
        Some(found) => format!("version must be {CONFIG_FILE_VERSION}, found {found}"),
        None => format!("`version = {CONFIG_FILE_VERSION}` is missing"),
    };
    Err(ConfigFileError::Version {
        path: path.to_path_buf(),
        reason,
    })
}

/// Declares an options struct — the settings of one command as given, every field an `Option` —
/// with its [`Overlay`] (flags over file, field by field) and its [`ConfigFile`]. The macro adds
/// the file's `version: Option<u32>` field itself, first, as a field no flag sets (`#[arg(skip)]`),
/// so the struct must derive `clap::Args`. The struct carries the derives and attributes written
/// before it (in Cursus: `serde::Deserialize` for the file and `clap::Args` for the flags, so that
/// one struct is both), and each field its own.
#[macro_export]
macro_rules! options_struct {
    (
        $(#[$struct_meta:meta])*
        $vis:vis struct $name:ident {
            $(
                $(#[$field_meta:meta])*
                $field_vis:vis $field:ident : Option<$type:ty>,
            )*
        }
    ) => {
        $(#[$struct_meta])*
        $vis struct $name {
            /// File format version; must be 1 (files only).
            #[arg(skip)]
            pub version: Option<u32>,
            $(
                $(#[$field_meta])*
                $field_vis $field: Option<$type>,
            )*
        }

        impl $crate::config_file::Overlay for $name {
            fn overridden_by(self, over: Self) -> Self {
                $name {
                    version: over.version.or(self.version),
                    $($field: over.$field.or(self.$field),)*
                }
            }
        }

        impl $crate::config_file::ConfigFile for $name {
            fn version(&self) -> Option<u32> {
                self.version
            }

            fn from_toml(
                path: &std::path::Path,
                text: &str,
            ) -> Result<Self, $crate::config_file::ConfigFileError> {
                $crate::config_file::from_toml(path, text)
            }
        }
    };
}

/// Options that can be laid over others: what every command does with its flags over its file.
pub trait Overlay {
    /// `self` with every field that `over` sets replaced by `over`'s.
    fn overridden_by(self, over: Self) -> Self;
}

/// A flag or file field whose value cannot be used: every command reports it as
/// `{field}: {reason}`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct InvalidField {
    /// The flag or field (`worker-timeout`, `slots`, …).
    pub field: &'static str,
    /// Why.
    pub reason: String,
}

/// The seconds of `field`: `value`, or `default` when it is not given, checked to be finite and in
/// `min..=max` (else `{value} is out of range: expected seconds in {min}..={max}`).
pub fn seconds(
    field: &'static str,
    value: Option<f64>,
    default: f64,
    min: f64,
    max: f64,
) -> Result<Duration, InvalidField> {
    let value = value.unwrap_or(default);
    if value.is_finite() && (min..=max).contains(&value) {
        Ok(Duration::from_secs_f64(value))
    } else {
        Err(InvalidField {
            field,
            reason: format!("{value} is out of range: expected seconds in {min}..={max}"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    crate::options_struct! {
        #[derive(Debug, Default, PartialEq, serde::Deserialize, clap::Args)]
        #[serde(deny_unknown_fields)]
        struct Shape {
            #[arg(long)]
            slots: Option<u32>,
            #[arg(long)]
            name: Option<String>,
        }
    }

    #[test]
    fn an_overlay_takes_every_field_it_sets() {
        let file = Shape {
            version: Some(1),
            slots: Some(2),
            name: Some("file".into()),
        };
        let flags = Shape {
            name: Some("flag".into()),
            ..Shape::default()
        };
        assert_eq!(
            file.overridden_by(flags),
            Shape {
                version: Some(1),
                slots: Some(2),
                name: Some("flag".into())
            }
        );
    }

    fn parsed(text: &str) -> Result<Shape, ConfigFileError> {
        Shape::from_toml(Path::new("w.toml"), text)
    }

    #[test]
    fn a_file_needs_version_1_and_known_fields() {
        assert_eq!(parsed("version = 1\nslots = 2\n").unwrap().slots, Some(2));
        assert_eq!(
            parsed("version = 2\n").unwrap_err().to_string(),
            "version: w.toml: version must be 1, found 2"
        );
        assert_eq!(
            parsed("slots = 2\n").unwrap_err().to_string(),
            "version: w.toml: `version = 1` is missing"
        );
        let unknown = parsed("version = 1\nslot = 2\n").unwrap_err().to_string();
        assert!(
            unknown.starts_with("configuration file w.toml: ") && unknown.contains("slot"),
            "{unknown}"
        );
        let missing = Shape::from_file(Path::new("/nonexistent/w.toml"));
        assert!(matches!(missing, Err(ConfigFileError::Read { .. })));
        let within = |value| seconds("f", Some(value), 1.0, 0.1, 2.0);
        assert_eq!(within(1.5), Ok(Duration::from_millis(1500)));
        assert_eq!(
            seconds("f", None, 1.0, 0.1, 2.0),
            Ok(Duration::from_secs(1))
        );
        for bad in [0.05, 2.5, f64::NAN, 1e20] {
            assert!(within(bad).is_err(), "{bad}");
        }
        assert_eq!(
            seconds("worker-timeout", Some(1e20), 10.0, 0.001, 86400.0)
                .unwrap_err()
                .to_string(),
            "worker-timeout: 100000000000000000000 is out of range: expected seconds in 0.001..=86400"
        );
    }
}
