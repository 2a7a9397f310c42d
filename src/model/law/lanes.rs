//! SIMD lanes for contact laws: the operations a law may use on a vector of overlaps and
//! normal velocities, implemented for one `f64` and for AVX2 (4 × f64) and AVX-512
//! (8 × f64) registers. A law written once against `Lanes` compiles, inside the pair
//! kernel's `#[target_feature]` functions, to exactly the instructions written by hand
//! before (every method is `#[inline(always)]`, so the intrinsic is inlined into the
//! caller with its features), and each lane does the scalar IEEE operation: same bits on
//! every instruction set. No fused multiply-add, on purpose.

/// Lane-wise IEEE arithmetic on f64.
pub trait Lanes: Copy {
    fn splat(v: f64) -> Self;
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
    fn div(self, o: Self) -> Self;
    fn sqrt(self) -> Self;
    /// `self.max(o)`; when `self` is NaN the result is `o`, as `f64::max(NaN, o)` and as
    /// `maxpd` (which returns its second operand on NaN).
    fn max(self, o: Self) -> Self;
}

impl Lanes for f64 {
    #[inline(always)]
    fn splat(v: f64) -> f64 {
        v
    }
    #[inline(always)]
    fn add(self, o: f64) -> f64 {
        self + o
    }
    #[inline(always)]
    fn sub(self, o: f64) -> f64 {
        self - o
    }
    #[inline(always)]
    fn mul(self, o: f64) -> f64 {
        self * o
    }
    #[inline(always)]
    fn div(self, o: f64) -> f64 {
        self / o
    }
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn max(self, o: f64) -> f64 {
        f64::max(self, o)
    }
}

/// Implements `Lanes` for an x86_64 register type from its intrinsics.
///
/// SAFETY of the generated methods: the type can only be built inside functions compiled
/// with the feature (the pair kernel's `#[target_feature]` passes, selected only when the
/// CPU has it), and every method is inlined there.
#[cfg(target_arch = "x86_64")]
macro_rules! x86_lanes {
    ($name:ident, $reg:ty, $set1:ident, $add:ident, $sub:ident, $mul:ident, $div:ident,
     $sqrt:ident, $max:ident, $doc:literal) => {
        #[doc = $doc]
        #[derive(Clone, Copy, Debug)]
        #[repr(transparent)]
        pub struct $name(pub $reg);

        impl Lanes for $name {
            #[inline(always)]
            fn splat(v: f64) -> Self {
                $name(unsafe { std::arch::x86_64::$set1(v) })
            }
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                $name(unsafe { std::arch::x86_64::$add(self.0, o.0) })
            }
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                $name(unsafe { std::arch::x86_64::$sub(self.0, o.0) })
            }
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                $name(unsafe { std::arch::x86_64::$mul(self.0, o.0) })
            }
            #[inline(always)]
            fn div(self, o: Self) -> Self {
                $name(unsafe { std::arch::x86_64::$div(self.0, o.0) })
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                $name(unsafe { std::arch::x86_64::$sqrt(self.0) })
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                $name(unsafe { std::arch::x86_64::$max(self.0, o.0) })
            }
        }
    };
}

#[cfg(target_arch = "x86_64")]
x86_lanes!(
    F64x4,
    std::arch::x86_64::__m256d,
    _mm256_set1_pd,
    _mm256_add_pd,
    _mm256_sub_pd,
    _mm256_mul_pd,
    _mm256_div_pd,
    _mm256_sqrt_pd,
    _mm256_max_pd,
    "Four f64 lanes in an AVX register; use only where AVX2 is enabled."
);

#[cfg(target_arch = "x86_64")]
x86_lanes!(
    F64x8,
    std::arch::x86_64::__m512d,
    _mm512_set1_pd,
    _mm512_add_pd,
    _mm512_sub_pd,
    _mm512_mul_pd,
    _mm512_div_pd,
    _mm512_sqrt_pd,
    _mm512_max_pd,
    "Eight f64 lanes in an AVX-512 register; use only where AVX-512F is enabled."
);
