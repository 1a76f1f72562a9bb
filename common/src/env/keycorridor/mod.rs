//! KeyCorridor (DESIGN §9.2).
