//! The motion fields a rider may share (`rendezvous.v1.ImuField`): nothing else is ever sent.

use crate::proto::ImuField;

/// A non-empty subset of {acceleration, rotation rate}.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Fields {
    pub acceleration: bool,
    pub rotation_rate: bool,
}

/// Fields that are not a non-empty set of known fields.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldsError(pub String);

impl std::fmt::Display for FieldsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for FieldsError {}

impl Fields {
    /// Both fields.
    pub const ALL: Fields = Fields { acceleration: true, rotation_rate: true };

    /// Field names (`acceleration`, `rotation_rate`) as a non-empty set.
    pub fn from_names<'a>(names: impl IntoIterator<Item = &'a str>) -> Result<Fields, FieldsError> {
        let mut fields = Fields { acceleration: false, rotation_rate: false };
        for name in names {
            match name {
                "acceleration" => fields.acceleration = true,
                "rotation_rate" => fields.rotation_rate = true,
                other => {
                    return Err(FieldsError(format!("unknown field {other:?}; known: acceleration, rotation_rate")))
                }
            }
        }
        fields.non_empty()
    }

    /// `ImuField` numbers as a set: each known and listed once, at least one.
    pub fn from_wire(numbers: &[i32]) -> Result<Fields, FieldsError> {
        let mut fields = Fields { acceleration: false, rotation_rate: false };
        for &number in numbers {
            let slot = match ImuField::try_from(number) {
                Ok(ImuField::Acceleration) => &mut fields.acceleration,
                Ok(ImuField::RotationRate) => &mut fields.rotation_rate,
                _ => return Err(FieldsError(format!("unknown field {number}"))),
            };
            if *slot {
                return Err(FieldsError(format!("field {number} listed twice")));
            }
            *slot = true;
        }
        fields.non_empty()
    }

    fn non_empty(self) -> Result<Fields, FieldsError> {
        if self.acceleration || self.rotation_rate {
            Ok(self)
        } else {
            Err(FieldsError("a grant shares at least one field".into()))
        }
    }

    /// The `ImuField` numbers, sorted (as the Python SDK writes them).
    pub fn to_wire(self) -> Vec<i32> {
        let mut out = Vec::with_capacity(2);
        if self.acceleration {
            out.push(ImuField::Acceleration as i32);
        }
        if self.rotation_rate {
            out.push(ImuField::RotationRate as i32);
        }
        out
    }
}
