//! Wide instructions for the hot loops, chosen at run time.
//!
//! The loops are written once, in plain safe Rust over fixed-width lanes (`[f32; LANES]`),
//! which LLVM turns into vector instructions. [`wide_fn!`](crate::wide_fn) compiles a
//! function a second time with AVX2 and FMA enabled and calls that one when the CPU has
//! them (checked once, at run time), so the portable build (x86-64 baseline, SSE2) still
//! gets 8-wide vectors on the machines that have them. Both versions perform the same
//! IEEE operations in the same order (Rust never contracts a multiply and an add into an
//! FMA on its own), so they give the same bits: `tests` compare them. Setting the
//! environment variable `BEVY_FLUID_MORPH_NO_SIMD` forces the baseline path (for
//! comparisons).

/// Lanes of the candidate filters (8 f32 = one AVX2 register).
pub const LANES: usize = 8;

/// Defines a function whose body is compiled twice: for the baseline and with AVX2 + FMA
/// enabled; a call takes the second where the CPU has them ([`wide_available`], checked
/// once). Write the whole hot loop in the body (what it inlines gets the wider
/// instructions; mark the helpers it calls `#[inline(always)]`). Both versions perform the
/// same IEEE operations in the same order, so they give the same bits.
///
/// Type parameters go in `<..>` as usual; const parameters follow in brackets:
/// `fn f<K: SphKernel> [const C: bool] (k: &K) -> f32 { .. }`. A last bracket entry after
/// a `;`, `[const C: bool; const WIDE: bool]` (or `[; const WIDE: bool]` alone), is not a
/// parameter of the function but of its body: `true` in the AVX2 + FMA copy, `false` in
/// the baseline, for bodies that call `std::arch` intrinsics (in `unsafe` blocks whose
/// safety is that `WIDE` holds only in the copy that runs after [`wide_available`]).
///
/// ```
/// bevy_fluid_morph::wide_fn! {
///     /// Sum of squares.
///     pub fn sum_sq(x: &[f32]) -> f32 {
///         x.iter().map(|v| v * v).sum()
///     }
/// }
/// assert_eq!(sum_sq(&[1.0, 2.0]), 5.0);
/// ```
#[macro_export]
macro_rules! wide_fn {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident ($($arg:ident : $ty:ty),* $(,)?) -> $ret:ty
        $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) -> $ret {
            #[inline(always)]
            fn body($($arg: $ty),*) -> $ret $body
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
            fn wide($($arg: $ty),*) -> $ret {
                body($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            if $crate::simd::wide_available() {
                // SAFETY: `wide` only enables target features (AVX2, FMA, BMI1/2,
                // LZCNT, POPCNT) that `wide_available` has checked this CPU supports.
                return unsafe { wide($($arg),*) };
            }
            body($($arg),*)
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident [; const $w:ident : bool]
        ($($arg:ident : $ty:ty),* $(,)?) -> $ret:ty
        $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) -> $ret {
            #[inline(always)]
            fn body<const $w: bool>($($arg: $ty),*) -> $ret $body
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
            fn wide($($arg: $ty),*) -> $ret {
                body::<true>($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            if $crate::simd::wide_available() {
                // SAFETY: `wide` only enables target features (AVX2, FMA, BMI1/2,
                // LZCNT, POPCNT) that `wide_available` has checked this CPU supports.
                return unsafe { wide($($arg),*) };
            }
            body::<false>($($arg),*)
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident <$($g:ident : $bound:path),+>
        [$(const $c:ident : $ct:ty),* ; const $w:ident : bool]
        ($($arg:ident : $ty:ty),* $(,)?) -> $ret:ty
        $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name<$($g: $bound),+ $(, const $c: $ct)*>($($arg: $ty),*) -> $ret {
            #[inline(always)]
            fn body<$($g: $bound),+ $(, const $c: $ct)*, const $w: bool>(
                $($arg: $ty),*
            ) -> $ret $body
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
            fn wide<$($g: $bound),+ $(, const $c: $ct)*>($($arg: $ty),*) -> $ret {
                body::<$($g),+ $(, $c)*, true>($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            if $crate::simd::wide_available() {
                // SAFETY: `wide` only enables target features (AVX2, FMA, BMI1/2,
                // LZCNT, POPCNT) that `wide_available` has checked this CPU supports.
                return unsafe { wide::<$($g),+ $(, $c)*>($($arg),*) };
            }
            body::<$($g),+ $(, $c)*, false>($($arg),*)
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident <$($g:ident : $bound:path),+> $([$(const $c:ident : $ct:ty),+])?
        ($($arg:ident : $ty:ty),* $(,)?) -> $ret:ty
        $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name<$($g: $bound),+ $($(, const $c: $ct)+)?>($($arg: $ty),*) -> $ret {
            #[inline(always)]
            fn body<$($g: $bound),+ $($(, const $c: $ct)+)?>($($arg: $ty),*) -> $ret $body
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
            fn wide<$($g: $bound),+ $($(, const $c: $ct)+)?>($($arg: $ty),*) -> $ret {
                body::<$($g),+ $($(, $c)+)?>($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            if $crate::simd::wide_available() {
                // SAFETY: `wide` only enables target features (AVX2, FMA, BMI1/2,
                // LZCNT, POPCNT) that `wide_available` has checked this CPU supports.
                return unsafe { wide::<$($g),+ $($(, $c)+)?>($($arg),*) };
            }
            body::<$($g),+ $($(, $c)+)?>($($arg),*)
        }
    };
}

/// Whether the functions of [`wide_fn!`](crate::wide_fn) take the AVX2 + FMA path on this
/// CPU (and the override `BEVY_FLUID_MORPH_NO_SIMD` is not set).
pub fn wide_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::sync::OnceLock;
        static WIDE: OnceLock<bool> = OnceLock::new();
        *WIDE.get_or_init(|| {
            std::env::var_os("BEVY_FLUID_MORPH_NO_SIMD").is_none()
                && std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
                && std::arch::is_x86_feature_detected!("bmi1")
                && std::arch::is_x86_feature_detected!("bmi2")
                && std::arch::is_x86_feature_detected!("lzcnt")
                && std::arch::is_x86_feature_detected!("popcnt")
        })
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// Bit `l` set where `d2[l] < r2` (false for NaN, as `<`).
///
/// On x86-64 two SSE compares and `movmskps` (SSE is part of the baseline, so this needs
/// no detection); LLVM turns the portable loop into a long chain of shuffles instead.
#[inline(always)]
pub fn below(d2: &[f32; LANES], r2: f32) -> u32 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_cmplt_ps, _mm_loadu_ps, _mm_movemask_ps, _mm_set1_ps};
        // SAFETY: SSE is enabled on every x86-64 target; the two unaligned loads read
        // `d2[0..4]` and `d2[4..8]`, inside the array.
        unsafe {
            let r = _mm_set1_ps(r2);
            let lo = _mm_movemask_ps(_mm_cmplt_ps(_mm_loadu_ps(d2.as_ptr()), r));
            let hi = _mm_movemask_ps(_mm_cmplt_ps(_mm_loadu_ps(d2.as_ptr().add(4)), r));
            (lo | (hi << 4)) as u32
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    below_portable(d2, r2)
}

/// Lane `l` is 1 where bit `l` of `mask` is set, else 0: a block's kept lanes as weights
/// to multiply by, so a lane loop needs no branch.
#[inline(always)]
pub fn lane_weights(mask: u32) -> [f32; LANES] {
    std::array::from_fn(|l| ((mask >> l) & 1) as f32)
}

/// [`below`] as a plain loop (the reference the tests compare it with).
#[inline(always)]
pub fn below_portable(d2: &[f32; LANES], r2: f32) -> u32 {
    let mut mask = 0u32;
    for (l, d) in d2.iter().enumerate() {
        mask |= ((*d < r2) as u32) << l;
    }
    mask
}

/// `PACK[mask]` lists the set bits of an 8-bit mask in increasing order, then zeros: the
/// lanes a block keeps, packed to the front.
pub(crate) static PACK: [[u32; LANES]; 1 << LANES] = {
    let mut t = [[0u32; LANES]; 1 << LANES];
    let mut m = 0;
    while m < (1 << LANES) {
        let (mut l, mut n) = (0, 0);
        while l < LANES {
            if m & (1 << l) != 0 {
                t[m][n] = l as u32;
                n += 1;
            }
            l += 1;
        }
        m += 1;
    }
    t
};

/// One block of a neighbour-list search without branches: of the points `k..k + LANES`
/// of `pts`, those in lanes `l < live`, `l != own`, with `|q - p|^2 < r2`, are written
/// to the front of `out` as slots `k + l` in increasing order (the rest of `out` is
/// left with other slots), and their number is returned; `closest[l]` is lowered to the
/// kept lane's squared distance. Distances as in [`SoaPoints::block`].
///
/// The plain version; [`pack_block_avx2`] gives the same result with eight-lane compares
/// and a permute.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn pack_block(
    pts: &SoaPoints,
    k: usize,
    q: glam::Vec3,
    r2: f32,
    live: usize,
    own: usize,
    out: &mut [u32; LANES],
    closest: &mut [f32; LANES],
) -> u32 {
    let (d2, mut mask) = pts.block(k, k + live.min(LANES), q, r2);
    mask &= !(1u32 << own.min(LANES));
    lower_kept(&d2, mask, closest);
    for (o, &l) in out.iter_mut().zip(&PACK[mask as usize]) {
        *o = (k as u32).wrapping_add(l);
    }
    mask.count_ones()
}

/// `|q - p_l|^2` of eight points, computed as `(dx dx + dy dy) + dz dz` with `d = q - p_l`
/// (the bits of `glam::Vec3::length_squared` of the difference; [`dist2_avx2`] matches).
#[inline(always)]
fn dist2(q: glam::Vec3, x: &[f32; LANES], y: &[f32; LANES], z: &[f32; LANES]) -> [f32; LANES] {
    std::array::from_fn(|l| {
        let (dx, dy, dz) = (q.x - x[l], q.y - y[l], q.z - z[l]);
        dx * dx + dy * dy + dz * dz
    })
}

/// `closest[l] = min(closest[l], d2[l])` for the lanes set in `mask` (selects).
#[inline(always)]
fn lower_kept(d2: &[f32; LANES], mask: u32, closest: &mut [f32; LANES]) {
    for (l, c) in closest.iter_mut().enumerate() {
        let d = if mask & (1 << l) != 0 {
            d2[l]
        } else {
            f32::INFINITY
        };
        *c = if d < *c { d } else { *c };
    }
}

/// [`pack_block`] with AVX2: the same lanes kept, the same slots written, the same
/// distances (multiplies and adds in the same order, no FMA).
///
/// # Safety
/// The CPU must have AVX2 (see [`wide_available`]); the function is safe to call from
/// code compiled with AVX2 enabled.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn pack_block_avx2(
    pts: &SoaPoints,
    k: usize,
    q: glam::Vec3,
    r2: f32,
    live: usize,
    own: usize,
    out: &mut [u32; LANES],
    closest: &mut [f32; LANES],
) -> u32 {
    use std::arch::x86_64::*;
    let x: &[f32; LANES] = pts.x[k..k + LANES].try_into().unwrap();
    let y: &[f32; LANES] = pts.y[k..k + LANES].try_into().unwrap();
    let z: &[f32; LANES] = pts.z[k..k + LANES].try_into().unwrap();
    let d2 = dist2_avx2(q, x, y, z);
    let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let near = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(d2, _mm256_set1_ps(r2)));
    let live = _mm256_cmpgt_epi32(_mm256_set1_epi32(live.min(LANES) as i32), lane);
    let own = _mm256_cmpeq_epi32(_mm256_set1_epi32(own.min(LANES) as i32), lane);
    let keep = _mm256_andnot_si256(own, _mm256_and_si256(near, live));
    let slots = _mm256_add_epi32(_mm256_set1_epi32(k as i32), lane);
    keep_and_pack_avx2(d2, keep, slots, out, closest)
}

/// `|q - p|^2` of eight points, as [`SoaPoints::block`] computes it (no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn dist2_avx2(
    q: glam::Vec3,
    x: &[f32; LANES],
    y: &[f32; LANES],
    z: &[f32; LANES],
) -> std::arch::x86_64::__m256 {
    use std::arch::x86_64::*;
    // SAFETY: each load reads exactly one `[f32; 8]` through its own pointer (unaligned
    // form), and AVX2 is enabled here.
    let (x, y, z) = unsafe {
        (
            _mm256_loadu_ps(x.as_ptr()),
            _mm256_loadu_ps(y.as_ptr()),
            _mm256_loadu_ps(z.as_ptr()),
        )
    };
    let dx = _mm256_sub_ps(_mm256_set1_ps(q.x), x);
    let dy = _mm256_sub_ps(_mm256_set1_ps(q.y), y);
    let dz = _mm256_sub_ps(_mm256_set1_ps(q.z), z);
    _mm256_add_ps(
        _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)),
        _mm256_mul_ps(dz, dz),
    )
}

/// The kept lanes (`keep`, all bits set per lane) of `ids` packed to the front of `out`,
/// `closest` lowered by their `d2` (`d < c ? d : c`, as the plain versions); returns how
/// many were kept.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn keep_and_pack_avx2(
    d2: std::arch::x86_64::__m256,
    keep: std::arch::x86_64::__m256i,
    ids: std::arch::x86_64::__m256i,
    out: &mut [u32; LANES],
    closest: &mut [f32; LANES],
) -> u32 {
    use std::arch::x86_64::*;
    let keep = _mm256_castsi256_ps(keep);
    let mask = _mm256_movemask_ps(keep) as u32;
    let d = _mm256_blendv_ps(_mm256_set1_ps(f32::INFINITY), d2, keep);
    // SAFETY: the loads and stores touch exactly `closest`, `out` and one row of `PACK`
    // (eight lanes each) through their own pointers (unaligned forms); AVX2 is enabled.
    unsafe {
        let c = _mm256_loadu_ps(closest.as_ptr());
        let lower = _mm256_cmp_ps::<_CMP_LT_OQ>(d, c);
        _mm256_storeu_ps(closest.as_mut_ptr(), _mm256_blendv_ps(c, d, lower));
        let perm = _mm256_loadu_si256(PACK[mask as usize].as_ptr().cast());
        _mm256_storeu_si256(
            out.as_mut_ptr().cast(),
            _mm256_permutevar8x32_epi32(ids, perm),
        );
    }
    mask.count_ones()
}

/// The lanes set in `mask` of `slots`, `x`, `y` and `z` written to the front of the four
/// destinations, in lane order (all eight lanes written), with `vpermd` / `vpermps` and
/// the permutes of [`PACK`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
#[allow(clippy::type_complexity)]
fn pack_avx2(
    mask: u32,
    slots: &[u32; LANES],
    x: &[f32; LANES],
    y: &[f32; LANES],
    z: &[f32; LANES],
    dst: (
        &mut [u32; LANES],
        &mut [f32; LANES],
        &mut [f32; LANES],
        &mut [f32; LANES],
    ),
) {
    use std::arch::x86_64::*;
    // SAFETY: every load and store touches exactly one `[_; 8]` (or one row of `PACK`)
    // through its own pointer, in unaligned form; AVX2 is enabled.
    unsafe {
        let perm = _mm256_loadu_si256(PACK[mask as usize].as_ptr().cast());
        let s = _mm256_loadu_si256(slots.as_ptr().cast());
        _mm256_storeu_si256(
            dst.0.as_mut_ptr().cast(),
            _mm256_permutevar8x32_epi32(s, perm),
        );
        for (src, out) in [(x, dst.1), (y, dst.2), (z, dst.3)] {
            let v = _mm256_loadu_ps(src.as_ptr());
            _mm256_storeu_ps(out.as_mut_ptr(), _mm256_permutevar8x32_ps(v, perm));
        }
    }
}

/// Most candidates a [`Cluster`] holds (more: the caller searches without one).
pub const CLUSTER_CAP: usize = 512;

/// The candidates of a group of queries that share a cell (a cluster-pair search, after
/// Pall & Hess 2013): the points within the search radius of the group's bounding box,
/// copied (slot and coordinates) into arrays of their own, so each query of the group
/// tests only these instead of the 27 cells. Kept in slot order, so a query finds its
/// neighbours in the same order as from the cells. `LANES` far points follow the last.
#[derive(Clone)]
pub struct Cluster {
    slot: [u32; CLUSTER_CAP + LANES],
    x: [f32; CLUSTER_CAP + LANES],
    y: [f32; CLUSTER_CAP + LANES],
    z: [f32; CLUSTER_CAP + LANES],
    len: usize,
}

impl Default for Cluster {
    fn default() -> Self {
        Self {
            slot: [0; CLUSTER_CAP + LANES],
            x: [FAR; CLUSTER_CAP + LANES],
            y: [FAR; CLUSTER_CAP + LANES],
            z: [FAR; CLUSTER_CAP + LANES],
            len: 0,
        }
    }
}

impl Cluster {
    /// Empties the cluster.
    fn clear(&mut self) {
        self.len = 0;
    }

    /// Number of candidates.
    pub fn len(&self) -> usize {
        self.len
    }

    /// No candidate.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The candidates' slots (or ids), in order.
    pub fn ids(&self) -> &[u32] {
        &self.slot[..self.len]
    }

    /// The candidates' coordinates `x`, `y`, `z`, each followed by `LANES` far points (the
    /// padding a filled cluster is sealed with), so blocks of `LANES` from any candidate
    /// on can be read whole.
    pub fn padded_coords(&self) -> (&[f32], &[f32], &[f32]) {
        let n = self.len + LANES;
        (&self.x[..n], &self.y[..n], &self.z[..n])
    }

    /// The first candidate whose id is above `id`, for a cluster whose ids ascend (filled
    /// from points in cell order, `ids` `None`); `len` when there is none.
    pub fn first_above(&self, id: u32) -> usize {
        self.slot[..self.len].partition_point(|&s| s <= id)
    }

    /// Whether another block of `LANES` fits.
    fn has_room(&self) -> bool {
        self.len <= CLUSTER_CAP - LANES
    }

    /// Fills the cluster with the points of `pts` in the slot ranges `rows` within
    /// `sqrt(r2)` of the box `[lo, hi]`, as `ids[slot]` or slots (`Cluster::push_block`,
    /// padding sealed); false, and the cluster unusable, if they do not fit.
    #[inline(always)]
    pub fn fill<const WIDE: bool>(
        &mut self,
        pts: &SoaPoints,
        ids: Option<&[u32]>,
        rows: &[std::ops::Range<usize>],
        lo: glam::Vec3,
        hi: glam::Vec3,
        r2: f32,
    ) -> bool {
        self.fill_from::<WIDE>(pts, ids, rows, &mut (0, 0), lo, hi, r2)
    }

    /// [`Cluster::fill`] in pieces, for candidate sets that may not fit: empties the
    /// cluster and fills it from the slot ranges `rows`, starting at `cursor` (row index,
    /// slot; `(0, 0)` to begin), until it is full or the rows are done, then seals it and
    /// moves `cursor` to where the next piece starts. Returns whether the rows are done.
    /// The pieces, in turn, hold the candidates one unbounded fill would, in the same
    /// order.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn fill_from<const WIDE: bool>(
        &mut self,
        pts: &SoaPoints,
        ids: Option<&[u32]>,
        rows: &[std::ops::Range<usize>],
        cursor: &mut (usize, usize),
        lo: glam::Vec3,
        hi: glam::Vec3,
        r2: f32,
    ) -> bool {
        self.clear();
        while let Some(row) = rows.get(cursor.0) {
            let mut k = cursor.1.max(row.start);
            while k < row.end {
                if !self.has_room() {
                    cursor.1 = k;
                    self.seal();
                    return false;
                }
                self.push_block::<WIDE>(pts, ids, k, lo, hi, r2, row.end - k);
                k += LANES;
            }
            *cursor = (cursor.0 + 1, 0);
        }
        self.seal();
        true
    }

    /// The coordinates and slot of candidate `c` (`c < len`).
    #[inline(always)]
    pub fn candidate(&self, c: usize) -> (glam::Vec3, u32) {
        (
            glam::Vec3::new(self.x[c], self.y[c], self.z[c]),
            self.slot[c],
        )
    }

    /// Puts the far padding after the last candidate (call once the cluster is complete).
    fn seal(&mut self) {
        let n = self.len;
        self.x[n..n + LANES].fill(FAR);
        self.y[n..n + LANES].fill(FAR);
        self.z[n..n + LANES].fill(FAR);
    }

    /// Appends those of the points `k..k + LANES` of `pts` in lanes `l < live` whose
    /// squared distance to the box `[lo, hi]` is below `r2`, in slot order, each as
    /// `ids[slot]` (`None`: the slot itself); returns how many. The box test never drops a
    /// point that some query inside the box would keep (float rounding is monotone). Needs
    /// [`Cluster::has_room`]. `WIDE` packs with AVX2 permutes (the same lanes in the same
    /// order): only from code compiled with AVX2 on a CPU that has it.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn push_block<const WIDE: bool>(
        &mut self,
        pts: &SoaPoints,
        ids: Option<&[u32]>,
        k: usize,
        lo: glam::Vec3,
        hi: glam::Vec3,
        r2: f32,
        live: usize,
    ) -> u32 {
        let x: &[f32; LANES] = pts.x[k..k + LANES].try_into().unwrap();
        let y: &[f32; LANES] = pts.y[k..k + LANES].try_into().unwrap();
        let z: &[f32; LANES] = pts.z[k..k + LANES].try_into().unwrap();
        let gap = |a: f32, lo: f32, hi: f32| {
            let below = lo - a;
            let above = a - hi;
            let g = if below > above { below } else { above };
            if g > 0.0 { g } else { 0.0 }
        };
        let mut d2 = [0.0f32; LANES];
        for l in 0..LANES {
            let (dx, dy, dz) = (
                gap(x[l], lo.x, hi.x),
                gap(y[l], lo.y, hi.y),
                gap(z[l], lo.z, hi.z),
            );
            d2[l] = dx * dx + dy * dy + dz * dz;
        }
        let mut mask = below(&d2, r2);
        if live < LANES {
            mask &= (1u32 << live) - 1;
        }
        let n = self.len;
        #[cfg(target_arch = "x86_64")]
        if WIDE {
            let slots: [u32; LANES] = match ids {
                Some(ids) => match ids.get(k..k + LANES) {
                    Some(s) => s.try_into().unwrap(),
                    // The last block: lanes past the points are never kept.
                    None => std::array::from_fn(|l| ids[(k + l).min(ids.len() - 1)]),
                },
                None => std::array::from_fn(|l| (k + l) as u32),
            };
            let dst = (
                (&mut self.slot[n..n + LANES]).try_into().unwrap(),
                (&mut self.x[n..n + LANES]).try_into().unwrap(),
                (&mut self.y[n..n + LANES]).try_into().unwrap(),
                (&mut self.z[n..n + LANES]).try_into().unwrap(),
            );
            // SAFETY: `WIDE` is true only in functions compiled with AVX2 that run after
            // `wide_available` found it on this CPU.
            unsafe { pack_avx2(mask, &slots, x, y, z, dst) };
            self.len += mask.count_ones() as usize;
            return mask.count_ones();
        }
        let lanes = &PACK[mask as usize];
        for (t, &l) in lanes.iter().enumerate() {
            let l = l as usize;
            // Unused lanes of `PACK` are 0 and slot `k` exists, so the lookup stays in
            // bounds without a branch.
            self.slot[n + t] = match ids {
                Some(ids) => ids[k + l],
                None => (k + l) as u32,
            };
            self.x[n + t] = x[l];
            self.y[n + t] = y[l];
            self.z[n + t] = z[l];
        }
        self.len += mask.count_ones() as usize;
        mask.count_ones()
    }

    /// The squared distances from `q` to the candidates `b..b + LANES` (as
    /// [`SoaPoints::block`] computes them; the far padding gives infinity) and which are
    /// below `r2`.
    #[inline(always)]
    pub fn block(&self, b: usize, q: glam::Vec3, r2: f32) -> ([f32; LANES], u32) {
        let (x, y, z) = self.coords(b);
        let d2 = dist2(q, x, y, z);
        let mask = below(&d2, r2);
        (d2, mask)
    }

    /// The coordinates of the candidates `b..b + LANES`.
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    pub fn coords(&self, b: usize) -> (&[f32; LANES], &[f32; LANES], &[f32; LANES]) {
        (
            self.x[b..b + LANES].try_into().unwrap(),
            self.y[b..b + LANES].try_into().unwrap(),
            self.z[b..b + LANES].try_into().unwrap(),
        )
    }

    /// The ids (or slots) of the candidates `b..b + LANES`.
    #[inline(always)]
    pub fn slots(&self, b: usize) -> &[u32; LANES] {
        self.slot[b..b + LANES].try_into().unwrap()
    }

    /// Like [`pack_block`] on the cluster's candidates `b..b + LANES`: those whose id is
    /// outside `skip` (`[lo, hi]`, inclusive: `[i, i]` drops the query itself, `[0, i]`
    /// every id up to it, `[u32::MAX; 2]` none; ids below `2^31`) with `|q - p|^2 < r2`
    /// (the distances computed as there) written to the front of `out` as their slots,
    /// their number returned, `closest` lowered.
    #[inline(always)]
    pub fn query_block(
        &self,
        b: usize,
        q: glam::Vec3,
        r2: f32,
        skip: [u32; 2],
        out: &mut [u32; LANES],
        closest: &mut [f32; LANES],
    ) -> u32 {
        let (d2, mut mask) = self.block(b, q, r2);
        for l in 0..LANES {
            let s = self.slot[b + l];
            mask &= !(((skip[0] <= s && s <= skip[1]) as u32) << l);
        }
        lower_kept(&d2, mask, closest);
        for (o, &l) in out.iter_mut().zip(&PACK[mask as usize]) {
            *o = self.slot[b + l as usize];
        }
        mask.count_ones()
    }

    /// [`Cluster::query_block`] with AVX2 (same lanes, slots and distances).
    ///
    /// # Safety
    /// The CPU must have AVX2 (see [`wide_available`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn query_block_avx2(
        &self,
        b: usize,
        q: glam::Vec3,
        r2: f32,
        skip: [u32; 2],
        out: &mut [u32; LANES],
        closest: &mut [f32; LANES],
    ) -> u32 {
        use std::arch::x86_64::*;
        let (x, y, z) = self.coords(b);
        let d2 = dist2_avx2(q, x, y, z);
        // SAFETY: the load reads exactly one `[u32; 8]` through its own pointer.
        let ids = unsafe { _mm256_loadu_si256(self.slots(b).as_ptr().cast()) };
        let near = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(d2, _mm256_set1_ps(r2)));
        // Signed compares: the ids are below 2^31, and `u32::MAX` reads as -1 (below all).
        let (lo, hi) = (
            _mm256_set1_epi32(skip[0] as i32),
            _mm256_set1_epi32(skip[1] as i32),
        );
        let outside = _mm256_or_si256(_mm256_cmpgt_epi32(ids, hi), _mm256_cmpgt_epi32(lo, ids));
        keep_and_pack_avx2(d2, _mm256_and_si256(outside, near), ids, out, closest)
    }
}

/// Cell-ordered coordinates as separate x / y / z arrays, so `LANES` consecutive points
/// load as one vector per axis. Each array holds `LANES` entries more than there are
/// points, far away ([`FAR`]), so a block of lanes may start at any point: the filters
/// never need a scalar tail.
#[derive(Debug, Clone, Default)]
pub struct SoaPoints {
    /// x of each point, then the padding.
    pub x: Vec<f32>,
    /// y of each point, then the padding.
    pub y: Vec<f32>,
    /// z of each point, then the padding.
    pub z: Vec<f32>,
}

/// The coordinate of the padding: far enough that a squared distance to it overflows to
/// infinity, finite so that a zero weight times an offset to it is zero, not NaN.
pub const FAR: f32 = 1e30;

impl SoaPoints {
    /// Resizes the three arrays to `n` points plus the padding (no allocation once grown);
    /// the points keep their values up to `n`, the padding is reset.
    pub fn resize(&mut self, n: usize) {
        for v in [&mut self.x, &mut self.y, &mut self.z] {
            if v.capacity() < n + LANES {
                // Exactly what is needed (no doubling: the copy is 12 bytes a point).
                v.reserve_exact(n + LANES - v.len());
            }
            v.resize(n, 0.0);
            v.extend_from_slice(&[FAR; LANES]);
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len().saturating_sub(LANES)
    }

    /// The smallest box holding the points (min, max); an inverted infinite box for
    /// none.
    pub fn bounds(&self) -> (glam::Vec3, glam::Vec3) {
        let n = self.len();
        let axis = |v: &[f32]| {
            v[..n]
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &c| {
                    (a.min(c), b.max(c))
                })
        };
        let ((x0, x1), (y0, y1), (z0, z1)) = (axis(&self.x), axis(&self.y), axis(&self.z));
        (glam::Vec3::new(x0, y0, z0), glam::Vec3::new(x1, y1, z1))
    }

    /// No point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Point `k`.
    #[inline(always)]
    pub fn at(&self, k: usize) -> glam::Vec3 {
        glam::Vec3::new(self.x[k], self.y[k], self.z[k])
    }

    /// Bytes held (capacity).
    pub fn heap_bytes(&self) -> usize {
        (self.x.capacity() + self.y.capacity() + self.z.capacity()) * 4
    }

    /// Squared distances from `q` to the points `k..k + LANES`, and which of them are
    /// below `r2` and before `end` (bit `l` for point `k + l`). The searches are loops
    /// over these blocks, written out by their callers (a closure the compiler does not
    /// inline loses the wide instructions).
    #[inline(always)]
    pub fn block(&self, k: usize, end: usize, q: glam::Vec3, r2: f32) -> ([f32; LANES], u32) {
        let x: &[f32; LANES] = self.x[k..k + LANES].try_into().unwrap();
        let y: &[f32; LANES] = self.y[k..k + LANES].try_into().unwrap();
        let z: &[f32; LANES] = self.z[k..k + LANES].try_into().unwrap();
        let d2 = dist2(q, x, y, z);
        let mut mask = below(&d2, r2);
        let live = end - k;
        if live < LANES {
            mask &= (1u32 << live) - 1;
        }
        (d2, mask)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn points(n: usize) -> (Vec<Vec3>, SoaPoints) {
        // A deterministic cloud (no rand dependency): a scrambled lattice.
        let p: Vec<Vec3> = (0..n)
            .map(|i| {
                let h = (i as u32).wrapping_mul(2_654_435_761);
                Vec3::new(
                    (h % 1000) as f32 * 1e-3,
                    ((h >> 10) % 1000) as f32 * 1e-3,
                    ((h >> 20) % 1000) as f32 * 1e-3,
                )
            })
            .collect();
        let mut s = SoaPoints::default();
        s.resize(n);
        assert_eq!(s.len(), n);
        for (k, q) in p.iter().enumerate() {
            (s.x[k], s.y[k], s.z[k]) = (q.x, q.y, q.z);
        }
        (p, s)
    }

    fn filtered(s: &SoaPoints, range: std::ops::Range<usize>, q: Vec3) -> Vec<(usize, u32)> {
        let mut out = Vec::new();
        let mut k = range.start;
        while k < range.end {
            let (d2, mask) = s.block(k, range.end, q, 0.09);
            for (l, d) in d2.iter().enumerate() {
                if mask & (1 << l) != 0 {
                    out.push((k + l, d.to_bits()));
                }
            }
            k += LANES;
        }
        out
    }

    crate::wide_fn! {
        fn filtered_wide(s: &SoaPoints, range: std::ops::Range<usize>, q: Vec3) -> Vec<(usize, u32)> {
            filtered(s, range, q)
        }
    }

    #[test]
    fn packed_blocks_keep_the_lanes_of_the_plain_test() {
        let (p, s) = points(300);
        for (qi, k, live, own) in [
            (3usize, 0usize, 8usize, 8usize),
            (40, 37, 3, 1),
            (150, 140, 20, 5),
            (299, 292, 8, 7),
            (7, 100, 1, 0),
            (9, 64, 8, usize::MAX),
        ] {
            let q = p[qi] + Vec3::new(0.01, -0.02, 0.005);
            let r2 = 0.2;
            let want: Vec<u32> = (0..LANES.min(live))
                .filter(|&l| l != own && (q - p[k + l]).length_squared() < r2)
                .map(|l| (k + l) as u32)
                .collect();
            let low = want
                .iter()
                .map(|&j| (q - p[j as usize]).length_squared())
                .fold(f32::INFINITY, f32::min);
            let mut out = [u32::MAX; LANES];
            let mut closest = [f32::INFINITY; LANES];
            let n = pack_block(&s, k, q, r2, live, own, &mut out, &mut closest) as usize;
            assert_eq!(&out[..n], &want[..], "plain, block at {k}");
            let c = closest.iter().copied().fold(f32::INFINITY, f32::min);
            assert_eq!(c.to_bits(), low.to_bits());
            #[cfg(target_arch = "x86_64")]
            if wide_available() {
                let mut out_w = [u32::MAX; LANES];
                let mut closest_w = [f32::INFINITY; LANES];
                // SAFETY: AVX2 was detected by `wide_available`.
                let nw =
                    unsafe { pack_block_avx2(&s, k, q, r2, live, own, &mut out_w, &mut closest_w) }
                        as usize;
                assert_eq!(&out_w[..nw], &want[..], "AVX2, block at {k}");
                let cw: Vec<u32> = closest_w.iter().map(|c| c.to_bits()).collect();
                let cp: Vec<u32> = closest.iter().map(|c| c.to_bits()).collect();
                assert_eq!(cw, cp);
            }
        }
    }

    #[test]
    fn lane_mask_matches_the_plain_comparison() {
        let vals = [
            0.0,
            -0.0,
            0.5,
            1.0,
            f32::NAN,
            f32::INFINITY,
            -1.0,
            f32::MIN_POSITIVE,
            1.0 - f32::EPSILON,
        ];
        for a in 0..vals.len() {
            for r2 in [0.0, 1.0, f32::INFINITY, f32::NAN] {
                let d2: [f32; LANES] = std::array::from_fn(|l| vals[(a + 3 * l) % vals.len()]);
                assert_eq!(below(&d2, r2), below_portable(&d2, r2), "{d2:?} < {r2}");
            }
        }
    }

    #[test]
    fn cluster_fills_pack_the_same_candidates_wide_and_plain() {
        let (p, s) = points(1000);
        let ids: Vec<u32> = (0..1000u32).map(|i| (i * 7919) % 1000).collect();
        let (lo, hi) = (p[400], p[400] + Vec3::splat(0.02));
        let rows = [0..1000, 3..45, 990..1000, 7..7];
        let read = |c: &Cluster| -> Vec<(u32, [u32; 3])> {
            (0..c.len())
                .map(|i| {
                    let (q, slot) = c.candidate(i);
                    (slot, q.to_array().map(f32::to_bits))
                })
                .collect()
        };
        // Every point of the rows within sqrt(r2) of the box, in row order.
        let want = |r2: f32, ids: Option<&[u32]>| -> Vec<u32> {
            rows.iter()
                .flat_map(|r| r.clone())
                .filter(|&k| {
                    let g = (lo - p[k]).max(p[k] - hi).max(Vec3::ZERO);
                    g.length_squared() < r2
                })
                .map(|k| ids.map_or(k as u32, |ids| ids[k]))
                .collect()
        };
        for ids in [None, Some(&ids[..])] {
            let r2 = 0.09;
            let mut plain = Cluster::default();
            assert!(plain.fill::<false>(&s, ids, &rows, lo, hi, r2));
            let want = want(r2, ids);
            assert!(want.len() > 50, "{} candidates", want.len());
            assert_eq!(read(&plain).iter().map(|c| c.0).collect::<Vec<_>>(), want);
            #[cfg(target_arch = "x86_64")]
            if wide_available() {
                #[target_feature(enable = "avx2")]
                fn wide_fill(
                    c: &mut Cluster,
                    s: &SoaPoints,
                    ids: Option<&[u32]>,
                    rows: &[std::ops::Range<usize>],
                    (lo, hi, r2): (Vec3, Vec3, f32),
                ) -> bool {
                    c.fill::<true>(s, ids, rows, lo, hi, r2)
                }
                let mut wide = Cluster::default();
                // SAFETY: `wide_available` found AVX2 on this CPU.
                assert!(unsafe { wide_fill(&mut wide, &s, ids, &rows, (lo, hi, r2)) });
                assert_eq!(read(&wide), read(&plain));
            }
        }
        // More candidates than a cluster holds (every point of the rows): in pieces, the
        // same candidates in order.
        let r2 = 3.0;
        let want = want(r2, None);
        assert!(want.len() > 2 * CLUSTER_CAP, "{} candidates", want.len());
        let mut slots = Vec::new();
        let (mut cursor, mut pieces) = ((0, 0), 0);
        let mut c = Cluster::default();
        loop {
            let done = c.fill_from::<false>(&s, None, &rows, &mut cursor, lo, hi, r2);
            slots.extend(read(&c).iter().map(|c| c.0));
            pieces += 1;
            if done {
                break;
            }
        }
        assert_eq!(slots, want);
        assert!(pieces >= 3);
    }

    #[test]
    fn filter_matches_the_scalar_distance_test_bit_for_bit() {
        let (p, s) = points(1000);
        for (qi, range) in [
            (3usize, 0..1000),
            (500, 17..530),
            (999, 990..997),
            (0, 5..5),
        ] {
            let q = p[qi] + Vec3::new(0.01, -0.02, 0.005);
            let want: Vec<(usize, u32)> = range
                .clone()
                .filter_map(|k| {
                    let d2 = (q - p[k]).length_squared();
                    (d2 < 0.09).then_some((k, d2.to_bits()))
                })
                .collect();
            assert!(!want.is_empty() || range.is_empty());
            // Baseline and wide versions, each against the scalar test.
            let base = filtered(&s, range.clone(), q);
            let wide = filtered_wide(&s, range.clone(), q);
            assert_eq!(base, want);
            assert_eq!(wide, want);
        }
    }
}
