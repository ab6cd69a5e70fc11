//! What the text formats (OBJ, OFF, ASCII STL) share.

use super::MeshError;

/// Parses every token as a number; the error is the first token that is not one.
pub(super) fn numbers<'a>(tokens: impl Iterator<Item = &'a str>) -> Result<Vec<f64>, &'a str> {
    tokens.map(|t| t.parse::<f64>().map_err(|_| t)).collect()
}

/// The text of a mesh file, or a parse error at the line where it stops being UTF-8.
pub(super) fn utf8<'a>(bytes: &'a [u8], file: &str) -> Result<&'a str, MeshError> {
    std::str::from_utf8(bytes).map_err(|e| MeshError::Parse {
        file: file.to_string(),
        line: 1 + bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count(),
        what: "the file is not text (invalid UTF-8)".to_string(),
    })
}
