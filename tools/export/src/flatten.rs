//! A sample as one flat CSV row: a serde serializer that walks the sample's fields in
//! declaration order (the `#[repr(C)]` order) and emits one cell per number, so every field a
//! sample has, now or later, gets a column without a hand-written list.
//!
//! Column names join the field path with `_`, with three rules:
//! - the header's fields lose the `header` prefix (`cycle`, `seq`);
//! - the stamps are named by their pipeline point (`stamp_telemetry_arrived_ns`, ...);
//! - a field named `<what>_pose` is shortened to `<what>` (`true_pose.x_m` -> `true_x_m`).
//!
//! A stamp the cycle never reached (0) is an empty cell, which pandas reads as NaN.
//!
//! Arrays get their index (`measured_0_right_rad_s`). Integers are written as integers; floats
//! as the shortest text that reads back to the same f64 (`0.1`, `5.0`, `1e-7`), non-finite ones as
//! `NaN`, `Inf`, `-Inf` (read by pandas, MATLAB and Scilab alike).

use serde::ser::{self, Serialize};
use shared_types::Stamp;
use std::fmt::{self, Write};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Seg {
    Field(&'static str),
    Index(usize),
}

enum Mode<'a> {
    Names(&'a mut Vec<String>),
    Values { out: &'a mut String, first: bool },
}

struct Flattener<'a> {
    path: Vec<Seg>,
    mode: Mode<'a>,
}

#[derive(Debug)]
pub struct FlattenError(String);

impl fmt::Display for FlattenError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for FlattenError {}

impl ser::Error for FlattenError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        FlattenError(msg.to_string())
    }
}

/// The column name of a field path.
fn column_name(path: &[Seg]) -> String {
    let path = match path.first() {
        Some(Seg::Field("header")) => &path[1..],
        _ => path,
    };
    if let [Seg::Field("stamps"), Seg::Field("ns"), Seg::Index(i)] = path {
        return match Stamp::ALL.get(*i) {
            Some(s) => format!("stamp_{}_ns", s.name()),
            None => format!("stamp_{i}_ns"),
        };
    }
    let mut name = String::new();
    for seg in path {
        if !name.is_empty() {
            name.push('_');
        }
        match seg {
            Seg::Field(f) => name.push_str(
                f.strip_suffix("_pose")
                    .filter(|s| !s.is_empty())
                    .unwrap_or(f),
            ),
            Seg::Index(i) => {
                let _ = write!(name, "{i}");
            }
        }
    }
    name
}

/// A float as a CSV cell.
pub fn write_f64(out: &mut String, v: f64) {
    if v.is_nan() {
        out.push_str("NaN");
    } else if v.is_infinite() {
        out.push_str(if v > 0.0 { "Inf" } else { "-Inf" });
    } else {
        // Debug is the shortest round-trip form, with an exponent for very small/large values.
        let _ = write!(out, "{v:?}");
    }
}

impl Flattener<'_> {
    fn is_stamp(&self) -> bool {
        let path = match self.path.first() {
            Some(Seg::Field("header")) => &self.path[1..],
            _ => &self.path[..],
        };
        matches!(
            path,
            [Seg::Field("stamps"), Seg::Field("ns"), Seg::Index(_)]
        )
    }

    fn leaf(&mut self, write: impl FnOnce(&mut String)) {
        match &mut self.mode {
            Mode::Names(names) => names.push(column_name(&self.path)),
            Mode::Values { out, first } => {
                if !*first {
                    out.push(',');
                }
                *first = false;
                write(out);
            }
        }
    }

    fn unsupported(what: &str) -> FlattenError {
        FlattenError(format!("a sample field of type {what} has no CSV form"))
    }
}

/// The column names of `T`'s rows.
pub fn column_names<T: Serialize>(sample: &T) -> Result<Vec<String>, FlattenError> {
    let mut names = Vec::new();
    let mut f = Flattener {
        path: Vec::new(),
        mode: Mode::Names(&mut names),
    };
    sample.serialize(&mut f)?;
    Ok(names)
}

/// Appends one row's cells (comma-separated, no newline) to `out`.
pub fn write_row<T: Serialize>(sample: &T, out: &mut String) -> Result<(), FlattenError> {
    let mut f = Flattener {
        path: Vec::new(),
        mode: Mode::Values { out, first: true },
    };
    sample.serialize(&mut f)
}

pub struct Compound<'f, 'a> {
    f: &'f mut Flattener<'a>,
    index: usize,
}

macro_rules! int {
    ($($m:ident: $t:ty),*) => {
        $(fn $m(self, v: $t) -> Result<(), FlattenError> {
            // A stamp of 0 is a pipeline point the cycle never reached: an empty cell, which
            // pandas reads as NaN, not a time of 0.
            let missing = v == 0 && self.is_stamp();
            self.leaf(|o| if !missing { let _ = write!(o, "{v}"); });
            Ok(())
        })*
    };
}

impl<'f, 'a> ser::Serializer for &'f mut Flattener<'a> {
    type Ok = ();
    type Error = FlattenError;
    type SerializeSeq = Compound<'f, 'a>;
    type SerializeTuple = Compound<'f, 'a>;
    type SerializeTupleStruct = Compound<'f, 'a>;
    type SerializeTupleVariant = ser::Impossible<(), FlattenError>;
    type SerializeMap = ser::Impossible<(), FlattenError>;
    type SerializeStruct = Compound<'f, 'a>;
    type SerializeStructVariant = ser::Impossible<(), FlattenError>;

    int!(serialize_i8: i8, serialize_i16: i16, serialize_i32: i32, serialize_i64: i64,
         serialize_u8: u8, serialize_u16: u16, serialize_u32: u32, serialize_u64: u64);

    fn serialize_bool(self, v: bool) -> Result<(), FlattenError> {
        self.leaf(|o| o.push(if v { '1' } else { '0' }));
        Ok(())
    }
    fn serialize_f32(self, v: f32) -> Result<(), FlattenError> {
        self.serialize_f64(v as f64)
    }
    fn serialize_f64(self, v: f64) -> Result<(), FlattenError> {
        self.leaf(|o| write_f64(o, v));
        Ok(())
    }
    fn serialize_char(self, v: char) -> Result<(), FlattenError> {
        let mut buf = [0u8; 4];
        self.serialize_str(v.encode_utf8(&mut buf))
    }
    fn serialize_str(self, v: &str) -> Result<(), FlattenError> {
        self.leaf(|o| {
            o.push('"');
            o.push_str(&v.replace('"', "\"\""));
            o.push('"');
        });
        Ok(())
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<(), FlattenError> {
        Err(Flattener::unsupported("bytes"))
    }
    fn serialize_none(self) -> Result<(), FlattenError> {
        self.leaf(|_| {});
        Ok(())
    }
    fn serialize_some<T: ?Sized + Serialize>(self, v: &T) -> Result<(), FlattenError> {
        v.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), FlattenError> {
        self.serialize_none()
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), FlattenError> {
        self.serialize_none()
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
    ) -> Result<(), FlattenError> {
        self.serialize_str(variant)
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        v: &T,
    ) -> Result<(), FlattenError> {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), FlattenError> {
        Err(Flattener::unsupported("enum"))
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Compound<'f, 'a>, FlattenError> {
        Ok(Compound { f: self, index: 0 })
    }
    fn serialize_tuple(self, _: usize) -> Result<Compound<'f, 'a>, FlattenError> {
        Ok(Compound { f: self, index: 0 })
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Compound<'f, 'a>, FlattenError> {
        Ok(Compound { f: self, index: 0 })
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, FlattenError> {
        Err(Flattener::unsupported("enum"))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, FlattenError> {
        Err(Flattener::unsupported("map"))
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Compound<'f, 'a>, FlattenError> {
        Ok(Compound { f: self, index: 0 })
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, FlattenError> {
        Err(Flattener::unsupported("enum"))
    }
}

impl Compound<'_, '_> {
    fn element<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), FlattenError> {
        self.f.path.push(Seg::Index(self.index));
        self.index += 1;
        let r = v.serialize(&mut *self.f);
        self.f.path.pop();
        r
    }
}

impl ser::SerializeSeq for Compound<'_, '_> {
    type Ok = ();
    type Error = FlattenError;
    fn serialize_element<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), FlattenError> {
        self.element(v)
    }
    fn end(self) -> Result<(), FlattenError> {
        Ok(())
    }
}

impl ser::SerializeTuple for Compound<'_, '_> {
    type Ok = ();
    type Error = FlattenError;
    fn serialize_element<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), FlattenError> {
        self.element(v)
    }
    fn end(self) -> Result<(), FlattenError> {
        Ok(())
    }
}

impl ser::SerializeTupleStruct for Compound<'_, '_> {
    type Ok = ();
    type Error = FlattenError;
    fn serialize_field<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), FlattenError> {
        self.element(v)
    }
    fn end(self) -> Result<(), FlattenError> {
        Ok(())
    }
}

impl ser::SerializeStruct for Compound<'_, '_> {
    type Ok = ();
    type Error = FlattenError;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        v: &T,
    ) -> Result<(), FlattenError> {
        self.f.path.push(Seg::Field(key));
        let r = v.serialize(&mut *self.f);
        self.f.path.pop();
        r
    }
    fn end(self) -> Result<(), FlattenError> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::{PoseEstimate, SetpointSample, Telemetry};

    #[test]
    fn names_follow_the_rules_and_are_unique() {
        let names = column_names(&Telemetry::default()).expect("names");
        assert_eq!(names[0], "cycle");
        assert_eq!(names[1], "seq");
        assert_eq!(names[2], "stamp_telemetry_arrived_ns");
        assert_eq!(names[9], "stamp_setpoint_applied_ns");
        assert_eq!(names[10], "n_periods");
        assert!(names.contains(&"measured_0_right_rad_s".to_string()));
        assert!(names.contains(&"measured_15_left_rad_s".to_string()));
        assert!(names.contains(&"setpoint_next_left_rad_s".to_string()));
        assert!(names.contains(&"true_theta_rad".to_string()));
        assert_eq!(
            names.last().map(String::as_str),
            Some("true_min_clearance_m")
        );
        let mut sorted = names.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(
            sorted.len(),
            names.len(),
            "duplicate column names: {names:?}"
        );

        let names = column_names(&PoseEstimate::default()).expect("names");
        assert!(names.contains(&"pose_x_m".to_string()));
        assert!(names.contains(&"predicted_theta_rad".to_string()));
        let names = column_names(&SetpointSample::default()).expect("names");
        assert!(names.contains(&"input_x_m".to_string()));
        assert!(names.contains(&"wheels_right_rad_s".to_string()));
    }

    #[test]
    fn a_row_has_one_cell_per_name_and_floats_read_back_exactly() {
        let mut s = SetpointSample::default();
        s.wheels.right_rad_s = 0.1 + 0.2;
        s.force_x = 1e-300;
        s.force_y = f64::NAN;
        s.distance_to_goal_m = f64::NEG_INFINITY;
        s.header.cycle = u64::MAX;
        let names = column_names(&s).expect("names");
        let mut row = String::new();
        write_row(&s, &mut row).expect("row");
        let cells: Vec<&str> = row.split(',').collect();
        assert_eq!(cells.len(), names.len());
        let cell = |n: &str| cells[names.iter().position(|x| x == n).expect(n)];
        assert_eq!(cell("cycle"), u64::MAX.to_string());
        assert_eq!(
            cell("wheels_right_rad_s")
                .parse::<f64>()
                .expect("f64")
                .to_bits(),
            (0.1f64 + 0.2).to_bits()
        );
        assert_eq!(cell("force_x").parse::<f64>().expect("f64"), 1e-300);
        assert_eq!(cell("force_y"), "NaN");
        assert_eq!(cell("distance_to_goal_m"), "-Inf");
    }

    #[test]
    fn a_stamp_never_reached_is_an_empty_cell_and_a_zero_value_is_not() {
        let mut s = SetpointSample::default();
        s.header.stamps.set(Stamp::TelemetryArrived, 123);
        s.header.seq = 0;
        let names = column_names(&s).expect("names");
        let mut row = String::new();
        write_row(&s, &mut row).expect("row");
        let cells: Vec<&str> = row.split(',').collect();
        assert_eq!(cells.len(), names.len());
        let cell = |n: &str| cells[names.iter().position(|x| x == n).expect(n)];
        assert_eq!(cell("stamp_telemetry_arrived_ns"), "123");
        assert_eq!(cell("stamp_planner_received_ns"), "", "not reached: empty");
        assert_eq!(cell("seq"), "0", "a real zero stays 0");
        assert_eq!(cell("state"), "0");
    }
}
