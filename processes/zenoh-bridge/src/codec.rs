//! The wire format of a sample on Zenoh: its `#[repr(C)]` layout, little-endian, padding zero
//! (docs/zenoh.md). Written field by field through serde rather than by copying the struct's
//! memory, because reading a struct's padding bytes (`PoseEstimate` and `Command` end with 4)
//! is undefined behaviour. The samples have no padding between fields, only at the end, so the
//! fields in declaration order at their natural sizes are exactly the `repr(C)` bytes
//! (`codec` tests compare both for every sample type).
//!
//! Only the types the samples are made of are supported: `i8`, `u32`, `i32`, `u64`, `f64`,
//! structs and fixed arrays. Anything else is an error, never a guess.
//!
//! The route and the map ([`encode_valid`]) are larger and mostly unused: they go as their
//! `repr(C)` bytes up to the end of their valid entries (their serialization writes only those
//! as a sequence, whose elements follow one another with no length: the `repr(C)` array's
//! first entries).

use serde::de::{self, DeserializeSeed, SeqAccess, Visitor};
use serde::ser::{self, Serialize};
use shared_types::Sample;

/// The largest sample (`Telemetry`, 448 bytes) fits.
pub const MAX_WIRE_BYTES: usize = 512;

/// A sample that cannot be encoded or decoded.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CodecError {
    #[error("{0} bytes received, the sample has {1}")]
    Size(usize, usize),
    #[error("a field of type {0} is not part of the wire format")]
    Unsupported(&'static str),
    #[error("the sample does not fit the buffer")]
    Overflow,
    #[error("{0}")]
    Custom(String),
}

impl ser::Error for CodecError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        Self::Custom(msg.to_string())
    }
}

impl de::Error for CodecError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        Self::Custom(msg.to_string())
    }
}

/// The largest variable sample (`MapSample`, 25,728 bytes) fits.
pub const MAX_VALID_WIRE_BYTES: usize = std::mem::size_of::<shared_types::MapSample>();

/// Encodes a route or map sample into `buf` (no allocation) and returns its wire bytes: the
/// `repr(C)` bytes up to the end of the last valid point or cell.
pub fn encode_valid<'b, T: Sample + Serialize>(
    sample: &T,
    buf: &'b mut [u8; MAX_VALID_WIRE_BYTES],
) -> Result<&'b [u8], CodecError> {
    let mut w = Writer {
        buf: &mut buf[..],
        pos: 0,
    };
    sample.serialize(&mut w)?;
    let written = w.pos;
    Ok(&buf[..written])
}

/// Encodes `sample` into `buf` (no allocation) and returns its wire bytes: exactly
/// `size_of::<T>()`, the tail padding zero.
pub fn encode<'b, T: Sample + Serialize>(
    sample: &T,
    buf: &'b mut [u8; MAX_WIRE_BYTES],
) -> Result<&'b [u8], CodecError> {
    let size = std::mem::size_of::<T>();
    if size > MAX_WIRE_BYTES {
        return Err(CodecError::Overflow);
    }
    let mut w = Writer {
        buf: &mut buf[..size],
        pos: 0,
    };
    sample.serialize(&mut w)?;
    let written = w.pos;
    buf[written..size].fill(0);
    Ok(&buf[..size])
}

/// Decodes a sample of type `T` from exactly `size_of::<T>()` wire bytes.
pub fn decode<T: Sample + serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, CodecError> {
    let size = std::mem::size_of::<T>();
    if bytes.len() != size {
        return Err(CodecError::Size(bytes.len(), size));
    }
    let mut r = Reader { bytes, pos: 0 };
    T::deserialize(&mut r)
}

struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
}

impl Writer<'_> {
    fn put(&mut self, bytes: &[u8]) -> Result<(), CodecError> {
        let end = self.pos + bytes.len();
        let dst = self
            .buf
            .get_mut(self.pos..end)
            .ok_or(CodecError::Overflow)?;
        dst.copy_from_slice(bytes);
        self.pos = end;
        Ok(())
    }
}

macro_rules! unsupported_ser {
    ($($f:ident($($t:ty),*)),* $(,)?) => {
        $(fn $f(self, $(_: $t),*) -> Result<(), CodecError> {
            Err(CodecError::Unsupported(stringify!($f)))
        })*
    };
}

impl ser::Serializer for &mut Writer<'_> {
    type Ok = ();
    type Error = CodecError;
    type SerializeSeq = Self;
    type SerializeTuple = Self;
    type SerializeTupleStruct = ser::Impossible<(), CodecError>;
    type SerializeTupleVariant = ser::Impossible<(), CodecError>;
    type SerializeMap = ser::Impossible<(), CodecError>;
    type SerializeStruct = Self;
    type SerializeStructVariant = ser::Impossible<(), CodecError>;

    fn serialize_u32(self, v: u32) -> Result<(), CodecError> {
        self.put(&v.to_le_bytes())
    }
    fn serialize_i32(self, v: i32) -> Result<(), CodecError> {
        self.put(&v.to_le_bytes())
    }
    fn serialize_u64(self, v: u64) -> Result<(), CodecError> {
        self.put(&v.to_le_bytes())
    }
    fn serialize_f64(self, v: f64) -> Result<(), CodecError> {
        self.put(&v.to_le_bytes())
    }
    fn serialize_i8(self, v: i8) -> Result<(), CodecError> {
        self.put(&v.to_le_bytes())
    }
    unsupported_ser!(
        serialize_bool(bool),
        serialize_i16(i16),
        serialize_i64(i64),
        serialize_u8(u8),
        serialize_u16(u16),
        serialize_f32(f32),
        serialize_char(char),
        serialize_str(&str),
        serialize_bytes(&[u8]),
        serialize_none(),
        serialize_unit(),
        serialize_unit_struct(&'static str),
    );
    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<(), CodecError> {
        Err(CodecError::Unsupported("option"))
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
    ) -> Result<(), CodecError> {
        Err(CodecError::Unsupported("enum"))
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: &T,
    ) -> Result<(), CodecError> {
        Err(CodecError::Unsupported("newtype"))
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), CodecError> {
        Err(CodecError::Unsupported("enum"))
    }
    /// The valid entries of a fixed array (route points, map cells), one after another.
    fn serialize_seq(self, _: Option<usize>) -> Result<Self, CodecError> {
        Ok(self)
    }
    fn serialize_tuple(self, _: usize) -> Result<Self, CodecError> {
        Ok(self)
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, CodecError> {
        Err(CodecError::Unsupported("tuple struct"))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, CodecError> {
        Err(CodecError::Unsupported("enum"))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, CodecError> {
        Err(CodecError::Unsupported("map"))
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self, CodecError> {
        Ok(self)
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, CodecError> {
        Err(CodecError::Unsupported("enum"))
    }
}

impl ser::SerializeSeq for &mut Writer<'_> {
    type Ok = ();
    type Error = CodecError;
    fn serialize_element<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), CodecError> {
        v.serialize(&mut **self)
    }
    fn end(self) -> Result<(), CodecError> {
        Ok(())
    }
}

impl ser::SerializeTuple for &mut Writer<'_> {
    type Ok = ();
    type Error = CodecError;
    fn serialize_element<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), CodecError> {
        v.serialize(&mut **self)
    }
    fn end(self) -> Result<(), CodecError> {
        Ok(())
    }
}

impl ser::SerializeStruct for &mut Writer<'_> {
    type Ok = ();
    type Error = CodecError;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        _: &'static str,
        v: &T,
    ) -> Result<(), CodecError> {
        v.serialize(&mut **self)
    }
    fn end(self) -> Result<(), CodecError> {
        Ok(())
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> Result<[u8; N], CodecError> {
        let end = self.pos + N;
        let src = self.bytes.get(self.pos..end).ok_or(CodecError::Overflow)?;
        self.pos = end;
        let mut out = [0u8; N];
        out.copy_from_slice(src);
        Ok(out)
    }
}

impl<'de> de::Deserializer<'de> for &mut Reader<'_> {
    type Error = CodecError;

    fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, CodecError> {
        Err(CodecError::Unsupported("self-describing value"))
    }
    fn deserialize_u32<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CodecError> {
        v.visit_u32(u32::from_le_bytes(self.take()?))
    }
    fn deserialize_i32<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CodecError> {
        v.visit_i32(i32::from_le_bytes(self.take()?))
    }
    fn deserialize_u64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CodecError> {
        v.visit_u64(u64::from_le_bytes(self.take()?))
    }
    fn deserialize_f64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CodecError> {
        v.visit_f64(f64::from_le_bytes(self.take()?))
    }
    fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, v: V) -> Result<V::Value, CodecError> {
        v.visit_seq(Fields { r: self, left: len })
    }
    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        fields: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, CodecError> {
        v.visit_seq(Fields {
            r: self,
            left: fields.len(),
        })
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i64 i128 u8 u16 u128 f32 char str string bytes byte_buf option unit
        unit_struct newtype_struct seq tuple_struct map enum identifier ignored_any
    }
}

struct Fields<'r, 'a> {
    r: &'r mut Reader<'a>,
    left: usize,
}

impl<'de> SeqAccess<'de> for Fields<'_, '_> {
    type Error = CodecError;
    fn next_element_seed<S: DeserializeSeed<'de>>(
        &mut self,
        seed: S,
    ) -> Result<Option<S::Value>, CodecError> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        seed.deserialize(&mut *self.r).map(Some)
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.left)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::{
        Command, CycleReport, PoseEstimate, PoseSample, SetpointSample, Telemetry, WheelPair,
    };

    /// Every field distinct and non-zero, so a misplaced field shows.
    fn header(k: u64) -> shared_types::Header {
        let mut h = shared_types::Header {
            cycle: k,
            seq: k + 1,
            ..Default::default()
        };
        for (i, s) in h.stamps.ns.iter_mut().enumerate() {
            *s = k * 100 + i as u64;
        }
        h
    }

    fn telemetry() -> Telemetry {
        let mut t = Telemetry {
            header: header(7),
            n_periods: 13,
            status: 9,
            pi_period_s: 0.036,
            lag_s: 0.012,
            setpoint_in_force: WheelPair {
                right_rad_s: 1.5,
                left_rad_s: -2.5,
            },
            setpoint_next: WheelPair {
                right_rad_s: 3.5,
                left_rad_s: 4.5,
            },
            last_setpoint_seq: 77,
            count_right: -12345,
            count_left: 54321,
            mcu_cycle: u32::MAX - 3,
            counts_per_wheel_rev: 576,
            true_pose: PoseSample {
                x_m: 0.1,
                y_m: -0.2,
                theta_rad: 3.0,
            },
            true_min_clearance_m: 0.25,
            ..Default::default()
        };
        for (i, m) in t.measured.iter_mut().enumerate() {
            *m = WheelPair {
                right_rad_s: i as f64 + 0.25,
                left_rad_s: -(i as f64) - 0.75,
            };
        }
        t
    }

    /// The sample's own memory, for the bytes of fields (not padding) only.
    fn memory<T>(v: &T, len: usize) -> Vec<u8> {
        // SAFETY: `len` covers only initialized field bytes (checked by the callers against
        // the pinned offsets): no padding is read.
        unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), len) }.to_vec()
    }

    fn roundtrip<T: Sample + Serialize + serde::de::DeserializeOwned + PartialEq>(
        v: &T,
        fields_len: usize,
    ) {
        let mut buf = [0xAAu8; MAX_WIRE_BYTES];
        let bytes = encode(v, &mut buf).expect("encodes").to_vec();
        assert_eq!(bytes.len(), std::mem::size_of::<T>(), "{}", T::SERVICE);
        assert_eq!(
            bytes[..fields_len],
            memory(v, fields_len)[..],
            "{}",
            T::SERVICE
        );
        assert!(bytes[fields_len..].iter().all(|b| *b == 0), "padding zero");
        assert!(
            decode::<T>(&bytes).expect("decodes") == *v,
            "{}",
            T::SERVICE
        );
        assert_eq!(
            decode::<T>(&bytes[1..]).map(|_| ()),
            Err(CodecError::Size(bytes.len() - 1, bytes.len()))
        );
    }

    #[test]
    fn every_sample_is_its_repr_c_bytes_little_endian_with_zero_padding() {
        const {
            assert!(
                cfg!(target_endian = "little"),
                "the memory comparison needs LE"
            )
        };
        roundtrip(&telemetry(), 448);
        let pose = PoseEstimate {
            header: header(3),
            pose: PoseSample {
                x_m: 1.0,
                y_m: 2.0,
                theta_rad: 3.0,
            },
            predicted: PoseSample {
                x_m: 4.0,
                y_m: 5.0,
                theta_rad: 6.0,
            },
            use_predicted: 1,
            link_status: 8,
            bridged_cycles: 2,
        };
        // 140 bytes of fields, 4 of tail padding.
        assert_eq!(std::mem::offset_of!(PoseEstimate, bridged_cycles), 136);
        roundtrip(&pose, 140);
        let setpoint = SetpointSample {
            header: header(4),
            wheels: WheelPair {
                right_rad_s: 0.5,
                left_rad_s: 0.25,
            },
            force_x: 1.25,
            force_y: -1.25,
            input_pose: pose.predicted,
            distance_to_goal_m: 0.75,
            state: 2,
            vortex_active: 1,
        };
        roundtrip(&setpoint, 152);
        roundtrip(
            &CycleReport {
                header: header(5),
                setpoint_seq: 11,
                wire_time_ns: 12,
            },
            96,
        );
        roundtrip(
            &Command {
                header: header(6),
                kind: 1,
            },
            84,
        );
    }

    /// The offsets docs/zenoh.md gives a client.
    #[test]
    fn the_documented_offsets_hold() {
        use std::mem::{offset_of, size_of};
        assert_eq!(offset_of!(Telemetry, n_periods), 80);
        assert_eq!(offset_of!(Telemetry, measured), 104);
        assert_eq!(offset_of!(Telemetry, setpoint_in_force), 360);
        assert_eq!(offset_of!(Telemetry, last_setpoint_seq), 392);
        assert_eq!(offset_of!(Telemetry, mcu_cycle), 408);
        assert_eq!(offset_of!(Telemetry, true_pose), 416);
        assert_eq!(offset_of!(Telemetry, true_min_clearance_m), 440);
        assert_eq!(offset_of!(PoseEstimate, predicted), 104);
        assert_eq!(offset_of!(PoseEstimate, use_predicted), 128);
        assert_eq!(offset_of!(SetpointSample, wheels), 80);
        assert_eq!(offset_of!(SetpointSample, input_pose), 112);
        assert_eq!(offset_of!(SetpointSample, distance_to_goal_m), 136);
        assert_eq!(offset_of!(SetpointSample, vortex_active), 148);
        assert_eq!(offset_of!(CycleReport, wire_time_ns), 88);
        assert_eq!(offset_of!(Command, kind), 80);
        let sizes = [
            size_of::<Telemetry>(),
            size_of::<PoseEstimate>(),
            size_of::<SetpointSample>(),
            size_of::<CycleReport>(),
            size_of::<Command>(),
        ];
        assert_eq!(sizes, [448, 144, 152, 96, 88]);
    }

    /// The goal samples: the offsets docs/zenoh.md gives, no padding, bytes = memory.
    #[test]
    fn the_goal_samples_are_their_documented_bytes() {
        use shared_types::{GoalSample, GoalStatusSample};
        use std::mem::{offset_of, size_of};
        assert_eq!(size_of::<GoalSample>(), 136);
        assert_eq!(offset_of!(GoalSample, id), 80);
        assert_eq!(offset_of!(GoalSample, source), 88);
        assert_eq!(offset_of!(GoalSample, mode), 92);
        assert_eq!(offset_of!(GoalSample, x_m), 96);
        assert_eq!(offset_of!(GoalSample, y_m), 104);
        assert_eq!(offset_of!(GoalSample, heading_rad), 112);
        assert_eq!(offset_of!(GoalSample, has_heading), 120);
        assert_eq!(offset_of!(GoalSample, precision_m), 128);
        assert_eq!(size_of::<GoalStatusSample>(), 136);
        assert_eq!(offset_of!(GoalStatusSample, id), 80);
        assert_eq!(offset_of!(GoalStatusSample, source), 88);
        assert_eq!(offset_of!(GoalStatusSample, state), 92);
        assert_eq!(offset_of!(GoalStatusSample, refusal), 96);
        assert_eq!(offset_of!(GoalStatusSample, x_m), 104);
        assert_eq!(offset_of!(GoalStatusSample, y_m), 112);
        assert_eq!(offset_of!(GoalStatusSample, mode), 100);
        assert_eq!(offset_of!(GoalStatusSample, estimated_error_m), 120);
        assert_eq!(offset_of!(GoalStatusSample, precision_m), 128);
        roundtrip(
            &GoalSample {
                header: header(8),
                id: 9,
                source: 3,
                mode: 1,
                x_m: 1.5,
                y_m: -2.5,
                heading_rad: 0.75,
                has_heading: 1,
                _pad: 0,
                precision_m: 0.1,
            },
            136,
        );
        roundtrip(
            &GoalStatusSample {
                header: header(9),
                id: 10,
                source: 3,
                state: 4,
                refusal: 2,
                mode: 1,
                x_m: 1.5,
                y_m: -2.5,
                estimated_error_m: 0.125,
                precision_m: 0.2,
            },
            136,
        );
    }

    /// The route and the map: their own memory up to the end of the valid points or cells.
    #[test]
    fn a_route_or_map_is_its_repr_c_bytes_up_to_its_last_valid_entry() {
        use shared_types::{MapSample, RoutePoint, RouteSample, MAP_SENSED};
        use std::mem::offset_of;
        let mut buf = Box::new([0xAAu8; MAX_VALID_WIRE_BYTES]);
        let mut route = RouteSample {
            header: header(10),
            reason: 2,
            n_points: 3,
            points_left_out: 0,
            replans: 4,
            length_m: 2.5,
            ..Default::default()
        };
        for (i, p) in route.points.iter_mut().enumerate().take(5) {
            *p = RoutePoint {
                x_m: i as f64 + 0.5,
                y_m: -(i as f64) - 0.25,
            };
        }
        assert_eq!(offset_of!(RouteSample, points), 104);
        let bytes = encode_valid(&route, &mut buf).expect("encodes").to_vec();
        assert_eq!(bytes.len(), 104 + 3 * 16, "the three valid points only");
        assert_eq!(bytes, memory(&route, bytes.len()));
        let mut map = Box::new(MapSample {
            header: header(11),
            source: MAP_SENSED,
            width: 3,
            height: 2,
            decimation: 4,
            origin_x_m: -1.5,
            origin_y_m: 2.25,
            cell_m: 0.08,
            occupied_cells: 1,
            maps: 7,
            ..Default::default()
        });
        map.cells[..6].copy_from_slice(&[0, 100, -1, 37, 5, -1]);
        let bytes = encode_valid(&*map, &mut buf).expect("encodes").to_vec();
        assert_eq!(bytes.len(), 128 + 6);
        assert_eq!(bytes, memory(&*map, bytes.len()));
    }

    #[test]
    fn a_nan_crosses_as_its_bits_for_the_receiver_to_refuse() {
        let mut s = SetpointSample::default();
        s.wheels.left_rad_s = f64::NAN;
        let mut buf = [0u8; MAX_WIRE_BYTES];
        let bytes = encode(&s, &mut buf).expect("encodes").to_vec();
        let back: SetpointSample = decode(&bytes).expect("decodes");
        assert!(back.wheels.left_rad_s.is_nan());
        assert!(back.check().is_err());
    }
}
