//! The one error type for a bad value, and the checks that make it: a stage's parameters,
//! a scene and a request (`MorphTo`) all name the field at fault and say what is wrong
//! with it, in the same words.

use glam::Vec3;

/// An error in one field, before the file name is attached (shown as
/// ``field `fluid.spacing`: must be positive, got 0``; `scene::SceneError::invalid` attaches
/// the file).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field `{field}`: {reason}")]
pub struct FieldError {
    /// Dotted path of the field, e.g. `fluid.blocks[0].max`.
    pub field: String,
    /// What is wrong, with the offending value.
    pub reason: String,
}

impl FieldError {
    /// An error for `field`.
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// The same error seen from one level up: its field becomes `prefix.field`.
    pub fn within(self, prefix: &str) -> Self {
        Self {
            field: format!("{prefix}.{}", self.field),
            reason: self.reason,
        }
    }
}

/// `v` is a finite number.
pub fn finite(field: &str, v: f32) -> Result<(), FieldError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(FieldError::new(
            field,
            format!("must be a finite number, got {v}"),
        ))
    }
}

/// Every component of `v` is finite.
pub fn finite3(field: &str, v: Vec3) -> Result<(), FieldError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(FieldError::new(
            field,
            format!("must be finite numbers, got ({}, {}, {})", v.x, v.y, v.z),
        ))
    }
}

/// `v` is finite and above zero.
pub fn positive(field: &str, v: f32) -> Result<(), FieldError> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(FieldError::new(field, format!("must be positive, got {v}")))
    }
}

/// `v` is finite and not below zero.
pub fn non_negative(field: &str, v: f32) -> Result<(), FieldError> {
    finite(field, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(FieldError::new(
            field,
            format!("must not be negative, got {v}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_the_field_and_nests() {
        let e = FieldError::new("radius", "must be positive, got 0").within("targets[1]");
        assert_eq!(e.field, "targets[1].radius");
        assert_eq!(
            e.to_string(),
            "field `targets[1].radius`: must be positive, got 0"
        );
    }
}
