//! Storage of the fused step on two threads in which no 4 KiB page holds state that both
//! threads write.
//!
//! A core's hardware prefetchers read ahead of a streaming loop up to the end of the page,
//! so with the two threads' particles adjacent in one array each core kept fetching the
//! lines the other one was writing, and the lines moved between the cores at every pass
//! (measured: a C test of two threads streaming adjacent halves of the same arrays ran
//! 40–50 % slower than with separate allocations or a 4 KiB gap). Here each thread's
//! x, z, vx, vz, fx, fz live in an allocation of their own, on pages of their own, for the
//! steps between two list builds; the records, which both threads read, are one array in
//! which the second thread's part starts a new page and neither part shares a page with
//! anything else.

use super::Rec;
use crate::model::Particles;

const PAGE: usize = 4096;
/// f64 and records per page.
const F64S: usize = PAGE / 8;
const RECS: usize = PAGE / 32;

/// The state x, z, vx, vz, fx, fz of the particles `lo..lo + len`, each array padded to a
/// multiple of 64 bytes, with a free page before and after (no neighbour shares a page).
#[derive(Debug, Clone, Default)]
pub(super) struct SlabStore {
    pub lo: usize,
    len: usize,
    buf: Vec<f64>,
}

impl SlabStore {
    /// Where x starts in `buf` (on a page boundary, at least one page in) and the stride of
    /// the arrays. A clone or a reallocation moves `buf`, so this is computed at each use.
    fn layout(&self) -> (usize, usize) {
        let addr = self.buf.as_ptr() as usize;
        let off = F64S + (PAGE - addr % PAGE) % PAGE / 8;
        (off, stride(self.len))
    }

    /// Copies the particles `lo..hi` of `p` in.
    pub fn load(&mut self, p: &Particles, lo: usize, hi: usize) {
        (self.lo, self.len) = (lo, hi - lo);
        self.buf.resize(6 * stride(self.len) + 3 * F64S, 0.0);
        let (off, stride) = self.layout();
        let from = [&p.x, &p.z, &p.vx, &p.vz, &p.fx, &p.fz];
        for (dst, src) in self.buf[off..].chunks_exact_mut(stride).zip(from) {
            dst[..hi - lo].copy_from_slice(&src[lo..hi]);
        }
    }

    /// Copies the particles back into `p`.
    pub fn store(&self, p: &mut Particles) {
        let (off, stride) = self.layout();
        let (lo, hi) = (self.lo, self.lo + self.len);
        let to = [
            &mut p.x, &mut p.z, &mut p.vx, &mut p.vz, &mut p.fx, &mut p.fz,
        ];
        for (src, dst) in self.buf[off..].chunks_exact(stride).zip(to) {
            dst[lo..hi].copy_from_slice(&src[..hi - lo]);
        }
    }

    /// The six arrays, in the order x, z, vx, vz, fx, fz.
    pub fn arrays(&mut self) -> [&mut [f64]; 6] {
        let (off, stride) = self.layout();
        let len = self.len;
        let mut it = self.buf[off..off + 6 * stride]
            .chunks_exact_mut(stride)
            .map(|a| &mut a[..len]);
        std::array::from_fn(|_| it.next().unwrap_or_default())
    }

    pub fn memory_bytes(&self) -> usize {
        8 * self.buf.capacity()
    }
}

/// The distance between the arrays of a slab of `len` particles: whole 64-byte lines.
fn stride(len: usize) -> usize {
    len.next_multiple_of(8).max(8)
}

/// The particle records, with a chosen record (the second thread's first) starting a page
/// and a free page before and after the whole.
#[derive(Debug, Clone, Default)]
pub(super) struct Records {
    buf: Vec<Rec>,
    off: usize,
    n: usize,
}

impl Records {
    /// Makes it `n` records long with record `cut` (the first if `cut >= n`) on a page
    /// boundary, keeping the content of the first records (of min(n, old n)).
    pub fn place(&mut self, n: usize, cut: usize) {
        if self.buf.len() < n + 3 * RECS {
            self.buf.resize(n + 3 * RECS, Rec::default());
        }
        let at = if cut < n { cut } else { 0 };
        // Records are 32-byte aligned, so the distance to the next page is whole records.
        let addr = self.buf.as_ptr() as usize + 32 * at;
        let off = RECS + (PAGE - addr % PAGE) % PAGE / 32;
        if off != self.off {
            let keep = self.n.min(n);
            self.buf.copy_within(self.off..self.off + keep, off);
        }
        (self.off, self.n) = (off, n);
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn get(&self) -> &[Rec] {
        &self.buf[self.off..self.off + self.n]
    }

    pub fn get_mut(&mut self) -> &mut [Rec] {
        &mut self.buf[self.off..self.off + self.n]
    }

    pub fn memory_bytes(&self) -> usize {
        32 * self.buf.capacity()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The layouts promise: the chosen record and each slab's x start a page, the content
    /// survives a move, and a load followed by a store gives back the same values.
    #[test]
    fn pages_are_where_the_layout_says_and_nothing_is_lost() {
        let mut r = Records::default();
        r.place(1000, 300);
        for (k, x) in r.get_mut().iter_mut().enumerate() {
            *x = Rec([k as f64; 4]);
        }
        for cut in [301, 77, 2000, 999] {
            r.place(1000, cut);
            let at = if cut < 1000 { cut } else { 0 };
            assert_eq!((&r.get()[at] as *const Rec as usize) % PAGE, 0, "cut {cut}");
            assert!(r
                .get()
                .iter()
                .enumerate()
                .all(|(k, x)| x.0 == [k as f64; 4]));
        }
        let mut p = Particles::default();
        let n = 1717;
        for a in [
            &mut p.x, &mut p.z, &mut p.vx, &mut p.vz, &mut p.fx, &mut p.fz,
        ] {
            *a = (0..n).map(|k| k as f64 * 0.5 - 3.0).collect();
        }
        let mut s = SlabStore::default();
        s.load(&p, 700, n);
        for a in s.arrays() {
            assert_eq!(a.len(), n - 700);
            assert_eq!(a[0], 347.0);
        }
        assert_eq!((s.arrays()[0].as_ptr() as usize) % PAGE, 0);
        let before = p.clone();
        p.vz[900] = 1e300;
        s.store(&mut p);
        assert_eq!(p.vz, before.vz);
        assert_eq!(p.x, before.x);
    }
}
