//! Scene errors. Every message names the file and, where one is at fault, the field.

use crate::check::FieldError;

/// Why a scene could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("{file}: cannot read the scene: {source}")]
    Io {
        /// The scene file.
        file: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid RON for a scene (syntax, unknown or missing field, wrong type).
    #[error("{file}:{line}:{column}: {message}")]
    Syntax {
        /// The scene file.
        file: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The parser's message (names the field where it can).
        message: String,
    },
    /// A mesh the scene names could not be read.
    #[error("{file}: field `{field}`: {source}")]
    Mesh {
        /// The scene file.
        file: String,
        /// Dotted path of the field naming the mesh.
        field: String,
        /// Why the mesh could not be read (names the mesh file).
        #[source]
        source: crate::io::mesh::MeshError,
    },
    /// The file parsed but a value is not allowed (negative spacing, NaN, over budget, ...).
    #[error("{file}: field `{field}`: {reason}")]
    Invalid {
        /// The scene file.
        file: String,
        /// Dotted path of the field.
        field: String,
        /// What is wrong.
        reason: String,
    },
}

impl SceneError {
    pub(crate) fn syntax(file: &str, e: ron::error::SpannedError) -> Self {
        SceneError::Syntax {
            file: file.to_string(),
            line: e.span.start.line,
            column: e.span.start.col,
            message: e.code.to_string(),
        }
    }

    /// `e` in the scene file `file`.
    pub fn invalid(file: impl Into<String>, e: FieldError) -> Self {
        SceneError::Invalid {
            file: file.into(),
            field: e.field,
            reason: e.reason,
        }
    }

    /// The field at fault, if the error concerns one field.
    pub fn field(&self) -> Option<&str> {
        match self {
            SceneError::Invalid { field, .. } | SceneError::Mesh { field, .. } => Some(field),
            _ => None,
        }
    }
}
