//! Two f64 lanes (x, z) for the per-particle gathers of pair forces (MD's pass 2 and the
//! static solver's FIRE gradient): one SSE2 operation for both components, each lane the
//! same IEEE operation as the scalar code, so the bits are the scalar sums'.

/// Two f64 lanes (x, z) added lane-wise: SSE2 (baseline on x86_64) halves the loads and adds
/// of pass 2; elsewhere plain pairs. The lanes are independent IEEE operations either way.
#[derive(Clone, Copy)]
pub(crate) struct V2(
    #[cfg(target_arch = "x86_64")] std::arch::x86_64::__m128d,
    #[cfg(not(target_arch = "x86_64"))] [f64; 2],
);

#[cfg(target_arch = "x86_64")]
impl V2 {
    #[inline(always)]
    pub(crate) fn new(x: f64, z: f64) -> V2 {
        // SAFETY (all of this impl): SSE2 is part of the x86_64 baseline.
        V2(unsafe { std::arch::x86_64::_mm_set_pd(z, x) })
    }
    #[inline(always)]
    pub(crate) fn load(v: &[f64; 2]) -> V2 {
        V2(unsafe { std::arch::x86_64::_mm_loadu_pd(v.as_ptr()) })
    }
    #[inline(always)]
    pub(crate) fn add(self, o: V2) -> V2 {
        V2(unsafe { std::arch::x86_64::_mm_add_pd(self.0, o.0) })
    }
    #[inline(always)]
    pub(crate) fn sub(self, o: V2) -> V2 {
        V2(unsafe { std::arch::x86_64::_mm_sub_pd(self.0, o.0) })
    }
    #[inline(always)]
    pub(crate) fn get(self) -> (f64, f64) {
        let mut out = [0.0; 2];
        unsafe { std::arch::x86_64::_mm_storeu_pd(out.as_mut_ptr(), self.0) };
        (out[0], out[1])
    }
}

#[cfg(not(target_arch = "x86_64"))]
impl V2 {
    pub(crate) fn new(x: f64, z: f64) -> V2 {
        V2([x, z])
    }
    pub(crate) fn load(v: &[f64; 2]) -> V2 {
        V2(*v)
    }
    pub(crate) fn add(self, o: V2) -> V2 {
        V2([self.0[0] + o.0[0], self.0[1] + o.0[1]])
    }
    pub(crate) fn sub(self, o: V2) -> V2 {
        V2([self.0[0] - o.0[0], self.0[1] - o.0[1]])
    }
    pub(crate) fn get(self) -> (f64, f64) {
        (self.0[0], self.0[1])
    }
}
