//! Scalar and vector aliases shared by the 2D model (and, later, the 3D
//! filament-chain model): the engine is written against these names so a
//! `Vec3` variant slots in without touching the physics code.

/// Floating-point type of the engine. Overlaps are ~1e-5 of positions, so
/// `f64` is required (f32 would resolve an overlap to only a few per cent).
pub type Real = f64;

/// A 2D vector for non-hot-path code (geometry, initial packing, outputs).
/// The hot loop works on structure-of-arrays slices instead.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vec2 {
    /// x component.
    pub x: Real,
    /// y component.
    pub y: Real,
}

impl Vec2 {
    /// The vector (x, y).
    pub const fn new(x: Real, y: Real) -> Self {
        Self { x, y }
    }
    /// Euclidean length
    /// v
    /// .
    pub fn norm(self) -> Real {
        self.x.hypot(self.y)
    }
    /// Dot product v·o.
    pub fn dot(self, o: Self) -> Real {
        self.x * o.x + self.y * o.y
    }
    /// Rotate counter-clockwise by `angle` radians.
    pub fn rotated(self, angle: Real) -> Self {
        let (s, c) = angle.sin_cos();
        Self::new(c * self.x - s * self.y, s * self.x + c * self.y)
    }
}

impl std::ops::Add for Vec2 {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y)
    }
}

impl std::ops::Sub for Vec2 {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y)
    }
}

impl std::ops::Mul<Real> for Vec2 {
    type Output = Self;
    fn mul(self, s: Real) -> Self {
        Self::new(self.x * s, self.y * s)
    }
}

/// Millimetres to metres.
pub const MM: Real = 1e-3;
/// Micrometres to metres.
pub const UM: Real = 1e-6;
/// Standard gravity, m/s², for converting the dead weight to a tension.
pub const G: Real = 9.81;
