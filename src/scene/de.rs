//! Strict deserialisation helpers for the scene schema. serde's derives are lenient in
//! three ways a scene file must not be:
//!
//! - a `[f32; 2]` takes the first two elements of a longer array and drops the rest;
//! - a struct deserialises from an array as well as from a table (`xsph = []` would
//!   give the default section);
//! - an internally tagged enum ignores `deny_unknown_fields` for its unit variants, so
//!   `initial = { kind = "rest", velocity = [1.0, 0.0] }` would drop the velocity.
//!
//! [`pair`] and [`table`] close the first two; [`FluidBlock`] and [`Initial`] deserialise
//! through flat structs that refuse unknown and foreign keys by name.

use super::obstacle::{Motion, Obstacle};
use super::{FluidBlock, Initial};
use serde::de::{self, DeserializeOwned, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;
use std::fmt;
use std::marker::PhantomData;

/// Exactly two numbers `[x, y]`; any other length is an error that says so.
pub fn pair<'de, D: Deserializer<'de>>(d: D) -> Result<[f32; 2], D::Error> {
    struct Pair;
    impl<'de> Visitor<'de> for Pair {
        type Value = [f32; 2];
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("an array of 2 numbers [x, y]")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[f32; 2], A::Error> {
            let x: f32 = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(0, &self))?;
            let y: f32 = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(1, &self))?;
            let mut n = 2;
            while seq.next_element::<IgnoredAny>()?.is_some() {
                n += 1;
            }
            if n != 2 {
                return Err(de::Error::invalid_length(n, &self));
            }
            Ok([x, y])
        }
    }
    d.deserialize_seq(Pair)
}

/// [`pair`] for an optional key.
pub fn opt_pair<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f32; 2]>, D::Error> {
    pair(d).map(Some)
}

/// A struct that must be written as a table (`[section]` or `{ ... }`), never an array.
pub fn table<'de, D: Deserializer<'de>, T: DeserializeOwned>(d: D) -> Result<T, D::Error> {
    struct Table<T>(PhantomData<T>);
    impl<'de, T: DeserializeOwned> Visitor<'de> for Table<T> {
        type Value = T;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a table (`[section]` or `{ key = value }`)")
        }
        fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<T, A::Error> {
            T::deserialize(de::value::MapAccessDeserializer::new(map))
        }
    }
    d.deserialize_map(Table(PhantomData))
}

/// [`table`] for an optional key.
pub fn opt_table<'de, D: Deserializer<'de>, T: DeserializeOwned>(d: D) -> Result<Option<T>, D::Error> {
    table(d).map(Some)
}

#[derive(Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "kebab-case")]
enum Shape {
    Box,
    Circle,
}

/// A `[[fluid]]` block as written: every key of every shape, checked after.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFluidBlock {
    shape: Shape,
    #[serde(default, deserialize_with = "opt_pair")]
    min: Option<[f32; 2]>,
    #[serde(default, deserialize_with = "opt_pair")]
    max: Option<[f32; 2]>,
    #[serde(default, deserialize_with = "opt_pair")]
    centre: Option<[f32; 2]>,
    #[serde(default)]
    radius: Option<f32>,
    #[serde(default, deserialize_with = "table")]
    initial: Initial,
}

impl<'de> Deserialize<'de> for FluidBlock {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let raw: RawFluidBlock = table(d)?;
        let foreign =
            |keys: &str, shape: &str| de::Error::custom(format!("{keys} belong to shape = \"{shape}\"; remove them or change `shape`"));
        match raw.shape {
            Shape::Box => {
                if raw.centre.is_some() || raw.radius.is_some() {
                    return Err(foreign("`centre` and `radius`", "circle"));
                }
                match (raw.min, raw.max) {
                    (Some(min), Some(max)) => Ok(FluidBlock::Box { min, max, initial: raw.initial }),
                    _ => Err(de::Error::custom("shape = \"box\" needs `min` = [x, y] and `max` = [x, y] (m), the corners of the block")),
                }
            }
            Shape::Circle => {
                if raw.min.is_some() || raw.max.is_some() {
                    return Err(foreign("`min` and `max`", "box"));
                }
                match (raw.centre, raw.radius) {
                    (Some(centre), Some(radius)) => Ok(FluidBlock::Circle { centre, radius, initial: raw.initial }),
                    _ => Err(de::Error::custom("shape = \"circle\" needs `centre` = [x, y] and `radius` (m)")),
                }
            }
        }
    }
}

#[derive(Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "kebab-case")]
enum ObstacleShape {
    Box,
    Circle,
    Polygon,
}

/// An `[[obstacle]]` as written: every key of every shape, checked after.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObstacle {
    shape: ObstacleShape,
    #[serde(default, deserialize_with = "opt_pair")]
    min: Option<[f32; 2]>,
    #[serde(default, deserialize_with = "opt_pair")]
    max: Option<[f32; 2]>,
    #[serde(default, deserialize_with = "opt_pair")]
    centre: Option<[f32; 2]>,
    #[serde(default)]
    radius: Option<f32>,
    #[serde(default)]
    points: Option<Vec<Point>>,
    #[serde(default, deserialize_with = "opt_table")]
    motion: Option<RawMotion>,
}

/// One `[x, y]` of a list, two numbers exactly (serde's own arrays take a longer one).
#[derive(Deserialize)]
struct Point(#[serde(deserialize_with = "pair")] [f32; 2]);

#[derive(Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "kebab-case")]
enum MotionKind {
    Fixed,
    Linear,
    Oscillate,
}

/// `motion = { kind = ..., ... }` as written: every key of every kind, checked after
/// (a tagged enum would lose the path of a bad value inside it).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMotion {
    kind: MotionKind,
    #[serde(default, deserialize_with = "opt_pair")]
    velocity: Option<[f32; 2]>,
    #[serde(default)]
    start: Option<f64>,
    #[serde(default)]
    stop: Option<f64>,
    #[serde(default, deserialize_with = "opt_pair")]
    amplitude: Option<[f32; 2]>,
    #[serde(default)]
    period: Option<f64>,
}

impl RawMotion {
    fn into_motion<E: de::Error>(self) -> Result<Motion, E> {
        let foreign =
            |keys: &str, kind: &str| E::custom(format!("{keys} belong to another motion than \"{kind}\"; remove them or change `kind`"));
        match self.kind {
            MotionKind::Fixed => match (self.velocity, self.start, self.stop, self.amplitude, self.period) {
                (None, None, None, None, None) => Ok(Motion::Fixed),
                _ => Err(foreign("`velocity`, `start`, `stop`, `amplitude` and `period`", "fixed")),
            },
            MotionKind::Linear => {
                if self.amplitude.is_some() || self.period.is_some() {
                    return Err(foreign("`amplitude` and `period`", "linear"));
                }
                match self.velocity {
                    Some(velocity) => Ok(Motion::Linear { velocity, start: self.start.unwrap_or(0.0), stop: self.stop }),
                    None => Err(E::custom("kind = \"linear\" needs `velocity` = [vx, vy] (m/s); `start` and `stop` (s) are optional")),
                }
            }
            MotionKind::Oscillate => {
                if self.velocity.is_some() || self.start.is_some() || self.stop.is_some() {
                    return Err(foreign("`velocity`, `start` and `stop`", "oscillate"));
                }
                match (self.amplitude, self.period) {
                    (Some(amplitude), Some(period)) => Ok(Motion::Oscillate { amplitude, period }),
                    _ => Err(E::custom("kind = \"oscillate\" needs `amplitude` = [ax, ay] (m) and `period` (s)")),
                }
            }
        }
    }
}

impl<'de> Deserialize<'de> for Obstacle {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let raw: RawObstacle = table(d)?;
        let foreign = |keys: &str, shape: &str| {
            de::Error::custom(format!("{keys} belong to another shape than \"{shape}\"; remove them or change `shape`"))
        };
        let motion = match raw.motion {
            Some(m) => m.into_motion()?,
            None => Motion::Fixed,
        };
        match raw.shape {
            ObstacleShape::Box => {
                if raw.centre.is_some() || raw.radius.is_some() || raw.points.is_some() {
                    return Err(foreign("`centre`, `radius` and `points`", "box"));
                }
                match (raw.min, raw.max) {
                    (Some(min), Some(max)) => Ok(Obstacle::Box { min, max, motion }),
                    _ => Err(de::Error::custom("shape = \"box\" needs `min` = [x, y] and `max` = [x, y] (m), its corners")),
                }
            }
            ObstacleShape::Circle => {
                if raw.min.is_some() || raw.max.is_some() || raw.points.is_some() {
                    return Err(foreign("`min`, `max` and `points`", "circle"));
                }
                match (raw.centre, raw.radius) {
                    (Some(centre), Some(radius)) => Ok(Obstacle::Circle { centre, radius, motion }),
                    _ => Err(de::Error::custom("shape = \"circle\" needs `centre` = [x, y] and `radius` (m)")),
                }
            }
            ObstacleShape::Polygon => {
                if raw.min.is_some() || raw.max.is_some() || raw.centre.is_some() || raw.radius.is_some() {
                    return Err(foreign("`min`, `max`, `centre` and `radius`", "polygon"));
                }
                match raw.points {
                    Some(points) => Ok(Obstacle::Polygon { points: points.into_iter().map(|p| p.0).collect(), motion }),
                    None => Err(de::Error::custom("shape = \"polygon\" needs `points` = [[x, y], ...] (m), counter-clockwise")),
                }
            }
        }
    }
}

#[derive(Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "kebab-case")]
enum InitialKind {
    Rest,
    Hydrostatic,
    Uniform,
    EllipticDrop,
}

/// `initial = { kind = ..., ... }` as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInitial {
    kind: InitialKind,
    #[serde(default, deserialize_with = "opt_pair")]
    velocity: Option<[f32; 2]>,
    #[serde(default)]
    a0: Option<f32>,
}

impl<'de> Deserialize<'de> for Initial {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let raw: RawInitial = table(d)?;
        let only = |key: &str, kind: &str| de::Error::custom(format!("`{key}` is only for kind = \"{kind}\"; remove it or change `kind`"));
        if raw.velocity.is_some() && raw.kind != InitialKind::Uniform {
            return Err(only("velocity", "uniform"));
        }
        if raw.a0.is_some() && raw.kind != InitialKind::EllipticDrop {
            return Err(only("a0", "elliptic-drop"));
        }
        Ok(match raw.kind {
            InitialKind::Rest => Initial::Rest,
            InitialKind::Hydrostatic => Initial::Hydrostatic,
            InitialKind::Uniform => Initial::Uniform {
                velocity: raw.velocity.ok_or_else(|| de::Error::custom("kind = \"uniform\" needs `velocity` = [vx, vy] (m/s)"))?,
            },
            InitialKind::EllipticDrop => {
                Initial::EllipticDrop { a0: raw.a0.ok_or_else(|| de::Error::custom("kind = \"elliptic-drop\" needs `a0` (1/s)"))? }
            }
        })
    }
}
