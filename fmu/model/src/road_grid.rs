//! A long cosine sum evaluated at a cost per call that does not depend on its number of terms.
//!
//! The random and ISO 8608 roads have hundreds to tens of thousands of terms; summing them at
//! every right-hand-side evaluation made the integrator's cost grow with the term count. Here
//! the sum `z(t) = Σ Aᵢ·cos(ωᵢ·t + φᵢ)` is sampled with its first two derivatives on the fixed
//! grid `tₙ = n·h` (origin t = 0, `h = GRID_PHASE_STEP/ω_max`), and between two nodes `z` is the
//! quintic Hermite interpolant of `(z, ż, z̈)` at both ends; `ż` is its derivative. The
//! interpolant is C² and its error is at most `Σ Aᵢ·(ωᵢ·h)⁶/46080` (≈ 1.7e-10 of `Σ Aᵢ`).
//!
//! Nodes are made in blocks of [`BLOCK`] intervals. A block's two end nodes are summed directly
//! from the phasors `e^{i(ωᵢ·tₙ + φᵢ)}`; its inner nodes are one type-1 non-uniform FFT of
//! the phasors at the block's centre node `c`: node `c + k` is `Re Σ Pᵢ·e^{ik·θᵢ}` with
//! `θᵢ = ωᵢ·h`, by Gaussian gridding (Greengard & Lee, SIAM Review 46, 2004; oversampling 2,
//! [`SPREAD`] grid points each side), whose error is below 1e-12 of `Σ Aᵢ`, far under the
//! interpolant's. Every node value depends only on its index, so the signal is the same
//! function of time however the integrator steps, restarts or goes back (state restore), and
//! a block's end equals the next block's start bit for bit. Two blocks are cached, enough for
//! one step that straddles a block boundary. A block costs `O(N + BLOCK·log BLOCK)` for `N`
//! terms, i.e. `O(N·ω_max/BLOCK + ω_max·log BLOCK)` per simulated second; each evaluation
//! costs `O(1)`.

use super::excitation::CosineSum;
use num_dual::DualNum;
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

/// Grid spacing times the highest frequency, `ω_max·h` [rad].
pub const GRID_PHASE_STEP: f64 = 0.15;

/// Intervals per block of nodes (even: the centre node is a node).
pub const BLOCK: usize = 16_384;

/// Grid points on each side of a term in the non-uniform FFT's Gaussian gridding (12: error
/// about `e^{−0.75π·12}` ≈ 5e-13 of `Σ Aᵢ` at oversampling 2).
pub const SPREAD: usize = 12;

/// Polynomial coefficients `c₀ … c₅` of one interval in `s = (t − tₙ)/h ∈ [0, 1]`.
type Quintic = [f64; 6];

/// One block of intervals `[b·BLOCK, (b+1)·BLOCK)`.
#[derive(Clone, Debug)]
struct Block {
    index: i64,
    intervals: Vec<Quintic>,
}

/// The two most recently used blocks, the newest first; shared, so that copying a
/// simulation (an FMU state) copies no block.
#[derive(Debug, Default)]
struct Cache {
    blocks: Vec<Arc<Block>>,
    /// The phasors at the end node of the last block made (the next block's start).
    edge: Option<(i64, Arc<Phasors>)>,
    /// The block synthesis' buffers, kept between blocks (not copied with the cache).
    scratch: Scratch,
}

impl Clone for Cache {
    fn clone(&self) -> Self {
        Cache {
            blocks: self.blocks.clone(),
            edge: self.edge.clone(),
            scratch: Scratch::default(),
        }
    }
}

/// The terms laid out for the node loop: one array per quantity, so that it vectorises.
#[derive(Clone, Debug, Default)]
struct Weights {
    /// `Aᵢ`, `Aᵢ·ωᵢ·h`, `Aᵢ·(ωᵢ·h)²`.
    value: Vec<f64>,
    rate: Vec<f64>,
    accel: Vec<f64>,
    /// `e^{iωᵢh·BLOCK/2}` as cosine and sine: from a block's start to its centre.
    half_cos: Vec<f64>,
    half_sin: Vec<f64>,
}

/// The phasors `e^{i(ωᵢ·tₙ + φᵢ)}` of every term at one node.
#[derive(Debug)]
struct Phasors {
    re: Vec<f64>,
    im: Vec<f64>,
}

/// Lanes of the node loop's partial sums (a fixed order of summation: results are bit-stable).
const LANES: usize = 4;

/// A slice in chunks of [`LANES`].
fn lanes(v: &[f64]) -> std::slice::ChunksExact<'_, f64> {
    v.chunks_exact(LANES)
}

/// A cosine sum sampled on a fixed grid and evaluated by quintic Hermite interpolation.
#[derive(Debug)]
pub struct GriddedSum {
    sum: CosineSum,
    /// The sum's highest frequency [rad/s] (0 for an empty sum).
    max_omega: f64,
    spacing: f64,
    /// `1/spacing` [1/s].
    inverse_spacing: f64,
    weights: Weights,
    nufft: Nufft,
    /// Behind a lock so that parameter sets can be shared between threads (harmonic balance);
    /// one FMU instance is used by one thread at a time, so the lock is never contended there.
    cache: Mutex<Cache>,
}

impl Clone for GriddedSum {
    fn clone(&self) -> Self {
        GriddedSum {
            sum: self.sum.clone(),
            max_omega: self.max_omega,
            spacing: self.spacing,
            inverse_spacing: self.inverse_spacing,
            weights: self.weights.clone(),
            nufft: self.nufft.clone(),
            cache: Mutex::new(self.lock().clone()),
        }
    }
}

impl PartialEq for GriddedSum {
    /// Two gridded sums are equal when they sample the same sum on the same grid.
    fn eq(&self, other: &Self) -> bool {
        self.sum == other.sum && self.spacing == other.spacing
    }
}

impl GriddedSum {
    /// The gridded form of `sum` (an empty sum or one at zero frequency gets a 1 s grid).
    pub fn new(sum: CosineSum) -> Self {
        let w = sum.max_omega();
        let spacing = if w > 0.0 { GRID_PHASE_STEP / w } else { 1.0 };
        // Padded to whole lanes with terms of zero weight.
        let padded = sum.terms.len().div_ceil(LANES) * LANES;
        let mut weights = Weights::default();
        for i in 0..padded {
            let (a, wh) = sum
                .terms
                .get(i)
                .map_or((0.0, 0.0), |c| (c.amplitude, c.omega * spacing));
            let (hs, hc) = (wh * (BLOCK / 2) as f64).sin_cos();
            weights.value.push(a);
            weights.rate.push(a * wh);
            weights.accel.push(a * wh * wh);
            weights.half_cos.push(hc);
            weights.half_sin.push(hs);
        }
        let nufft = Nufft::new(sum.terms.iter().map(|c| c.omega * spacing));
        GriddedSum {
            sum,
            max_omega: w,
            spacing,
            inverse_spacing: 1.0 / spacing,
            weights,
            nufft,
            cache: Mutex::new(Cache::default()),
        }
    }

    /// The sum this samples.
    pub fn sum(&self) -> &CosineSum {
        &self.sum
    }

    /// The sum's highest frequency [rad/s], kept from construction (the sum may have tens of
    /// thousands of terms).
    pub fn max_omega(&self) -> f64 {
        self.max_omega
    }

    /// Grid spacing h [s].
    pub fn spacing(&self) -> f64 {
        self.spacing
    }

    /// `(z(t), ż(t))` of the interpolant. Generic so that dual numbers give `z̈` as well.
    pub fn eval<T: DualNum<Primitive = f64> + Copy>(&self, t: T) -> (T, T) {
        let x = t.re() * self.inverse_spacing;
        // The floor by truncation (no libm call); a saturating conversion: beyond ±9e18
        // nodes the phase is meaningless anyway.
        let truncated = x as i64;
        let n = truncated - i64::from((truncated as f64) > x);
        let block = n.div_euclid(BLOCK as i64);
        let c = self.interval(block, n.rem_euclid(BLOCK as i64) as usize);
        let s = (t - n as f64 * self.spacing) * self.inverse_spacing;
        let z = ((((s * c[5] + c[4]) * s + c[3]) * s + c[2]) * s + c[1]) * s + c[0];
        let dz = (((s * (5.0 * c[5]) + 4.0 * c[4]) * s + 3.0 * c[3]) * s + 2.0 * c[2]) * s + c[1];
        (z, dz * self.inverse_spacing)
    }

    /// Coefficients of interval `offset` of block `block`, making the block if it is not cached.
    fn interval(&self, block: i64, offset: usize) -> Quintic {
        let mut cache = self.lock();
        if let Some(i) = cache.blocks.iter().position(|b| b.index == block) {
            if i > 0 {
                cache.blocks.swap(0, i);
            }
        } else {
            // The older block's storage is reused once two are cached (unless a copy of the
            // simulation still holds it).
            let reused = match cache.blocks.len() {
                0 | 1 => None,
                _ => cache.blocks.pop().and_then(|b| Arc::try_unwrap(b).ok()),
            };
            let intervals = reused.map_or_else(|| Vec::with_capacity(BLOCK), |b| b.intervals);
            let made = self.make_block(block, intervals, &mut cache);
            cache.blocks.insert(0, Arc::new(made));
        }
        cache.blocks[0].intervals[offset]
    }

    /// The cache; a panic elsewhere cannot leave it inconsistent (blocks are whole values).
    fn lock(&self) -> MutexGuard<'_, Cache> {
        self.cache.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The phasors at node `n`, computed directly (padding terms get phasor 0).
    fn phasors_at(&self, n: i64) -> Phasors {
        let t = n as f64 * self.spacing;
        let padded = self.weights.value.len();
        let mut p = Phasors {
            re: vec![0.0; padded],
            im: vec![0.0; padded],
        };
        for (i, c) in self.sum.terms.iter().enumerate() {
            (p.im[i], p.re[i]) = (c.omega * t + c.phase).sin_cos();
        }
        p
    }

    /// `(z, h·ż, h²·z̈)` at a node from its phasors.
    fn node_values(&self, p: &Phasors) -> [f64; 3] {
        let w = &self.weights;
        let mut acc = [[0.0; LANES]; 3];
        let weights = lanes(&w.value).zip(lanes(&w.rate)).zip(lanes(&w.accel));
        for (((a, b), c), (re, im)) in weights.zip(lanes(&p.re).zip(lanes(&p.im))) {
            for l in 0..LANES {
                acc[0][l] += a[l] * re[l];
                acc[1][l] -= b[l] * im[l];
                acc[2][l] -= c[l] * re[l];
            }
        }
        acc.map(|lanes| lanes.iter().sum())
    }

    /// Every interval of block `block` into `intervals` (cleared first): the end nodes summed
    /// directly (so a block's end equals the next block's start bit for bit), the inner ones
    /// by the non-uniform FFT of the phasors at the centre node.
    fn make_block(&self, block: i64, mut intervals: Vec<Quintic>, cache: &mut Cache) -> Block {
        let first = block.saturating_mul(BLOCK as i64);
        let last = first.saturating_add(BLOCK as i64);
        // Each edge's phasors are direct sums (a function of the node index alone), so the
        // previous block's end serves as this one's start.
        let start = match cache.edge.take() {
            Some((node, p)) if node == first => p,
            _ => Arc::new(self.phasors_at(first)),
        };
        let end = Arc::new(self.phasors_at(last));
        // The centre's phasors: the start's turned by e^{iθᵢ·BLOCK/2}.
        let w = &self.weights;
        let centre: Vec<Complex<f64>> = (0..self.sum.terms.len())
            .map(|i| {
                Complex::new(start.re[i], start.im[i]) * Complex::new(w.half_cos[i], w.half_sin[i])
            })
            .collect();
        let weighted = |k: &[f64]| -> Vec<Complex<f64>> {
            centre.iter().zip(k).map(|(p, &a)| p * a).collect()
        };
        let (value, rate, accel) = (weighted(&w.value), weighted(&w.rate), weighted(&w.accel));
        let (start_node, end_node) = (self.node_values(&start), self.node_values(&end));
        cache.edge = Some((last, end));
        let at = self.nufft.sums([&value, &rate, &accel], &mut cache.scratch);
        let node = |k: usize| [at(0, k).re, -at(1, k).im, -at(2, k).re];
        intervals.clear();
        let mut previous = start_node;
        for k in 1..=BLOCK {
            let next = if k == BLOCK { end_node } else { node(k) };
            intervals.push(quintic(previous, next));
            previous = next;
        }
        Block {
            index: block,
            intervals,
        }
    }
}

/// The type-1 non-uniform FFT of a block: for weights `wᵢ` at phase steps `θᵢ` (the terms'
/// `ωᵢ·h`), `S(n) = Σ wᵢ·e^{i(n − BLOCK/2)·θᵢ}` at every node `n = 0 … BLOCK` of the block,
/// by Gaussian gridding on a periodic grid of `2·BLOCK` points and one FFT (Greengard & Lee
/// 2004, eqs 9–12, with `M = BLOCK` modes, oversampling `R = 2` and `M_sp = SPREAD`; the
/// Gaussian's values at a term's grid points as `E₁·E₂ʲ·E₃(j)`, their "fast gridding").
#[derive(Clone)]
struct Nufft {
    /// Per term: the first of its `2·SPREAD` grid points (mod the grid), `E₁ = e^{−δ²/4τ}`
    /// and `E₂ = e^{Δ·δ/2τ}` for its offset `δ` from the grid point at or below it.
    terms: Vec<(usize, f64, f64)>,
    /// `E₃(j) = e^{−(jΔ)²/4τ}` for `j = 1 − SPREAD … SPREAD`.
    gaussian: Box<[f64; 2 * SPREAD]>,
    /// `√(π/τ)·e^{k²τ}/grid` for `k = −BLOCK/2 … BLOCK/2`: undoes the Gaussian.
    deconvolution: Vec<f64>,
    fft: Arc<dyn Fft<f64>>,
}

impl std::fmt::Debug for Nufft {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Nufft {{ terms: {}, grid: {GRID} }}", self.terms.len())
    }
}

/// Points of the non-uniform FFT's periodic grid (oversampling 2).
const GRID: usize = 2 * BLOCK;

/// The block synthesis' buffers: the gridded weights and the FFT's scratch.
#[derive(Debug, Default)]
struct Scratch {
    grids: Vec<Complex<f64>>,
    fft: Vec<Complex<f64>>,
}

impl Nufft {
    /// The plan for terms with phase steps `thetas` [rad per node].
    fn new(thetas: impl Iterator<Item = f64>) -> Self {
        use std::f64::consts::PI;
        let (modes, r) = (BLOCK as f64, 2.0);
        let tau = PI * SPREAD as f64 / (modes * modes * r * (r - 0.5));
        let step = 2.0 * PI / GRID as f64;
        let terms = thetas
            .map(|theta| {
                // The term sits at −θ: the forward FFT's e^{−ikξ} then gives e^{+ikθ}.
                let below = (-theta / step).floor();
                let offset = -theta - below * step;
                let first = (below as i64 + 1 - SPREAD as i64).rem_euclid(GRID as i64) as usize;
                let e1 = (-offset * offset / (4.0 * tau)).exp();
                (first, e1, (step * offset / (2.0 * tau)).exp())
            })
            .collect();
        let gaussian = Box::new(std::array::from_fn(|m| {
            let d = (m as f64 + 1.0 - SPREAD as f64) * step;
            (-d * d / (4.0 * tau)).exp()
        }));
        let half = BLOCK as i64 / 2;
        let deconvolution = (-half..=half)
            .map(|k| (PI / tau).sqrt() * ((k * k) as f64 * tau).exp() / GRID as f64)
            .collect();
        let fft = FftPlanner::new().plan_fft_forward(GRID);
        Nufft {
            terms,
            gaussian,
            deconvolution,
            fft,
        }
    }

    /// The Gaussian at the `2·SPREAD` grid points of a term with `E₁`, `E₂`.
    fn kernel(&self, e1: f64, e2: f64) -> [f64; 2 * SPREAD] {
        let mut power = e1 * e2.powi(1 - SPREAD as i32);
        std::array::from_fn(|m| {
            let v = power * self.gaussian[m];
            power *= e2;
            v
        })
    }

    /// `S(n)` at node `n = 0 … BLOCK` of each weight vector (one weight per term), by
    /// `at(q, n)` for weight vector `q`.
    fn sums<'a, const K: usize>(
        &'a self,
        weights: [&[Complex<f64>]; K],
        scratch: &'a mut Scratch,
    ) -> impl Fn(usize, usize) -> Complex<f64> + 'a {
        scratch.grids.clear();
        scratch.grids.resize(K * GRID, Complex::new(0.0, 0.0));
        for (i, &(first, e1, e2)) in self.terms.iter().enumerate() {
            let g = self.kernel(e1, e2);
            for (q, grid) in scratch.grids.chunks_exact_mut(GRID).enumerate() {
                let w = weights[q][i];
                if first + 2 * SPREAD <= GRID {
                    for (f, &gm) in grid[first..first + 2 * SPREAD].iter_mut().zip(&g) {
                        *f += w * gm;
                    }
                } else {
                    for (m, &gm) in g.iter().enumerate() {
                        grid[(first + m) % GRID] += w * gm;
                    }
                }
            }
        }
        let need = self.fft.get_inplace_scratch_len();
        scratch.fft.resize(need, Complex::new(0.0, 0.0));
        for grid in scratch.grids.chunks_exact_mut(GRID) {
            self.fft.process_with_scratch(grid, &mut scratch.fft);
        }
        let grids = &scratch.grids;
        let half = BLOCK as i64 / 2;
        move |q: usize, n: usize| {
            let k = n as i64 - half;
            grids[q * GRID + k.rem_euclid(GRID as i64) as usize] * self.deconvolution[n]
        }
    }
}

/// The quintic in `s ∈ [0, 1]` with values, first and second derivatives (scaled by h, h²)
/// `a` at s = 0 and `b` at s = 1.
fn quintic(a: [f64; 3], b: [f64; 3]) -> Quintic {
    let (c0, c1, c2) = (a[0], a[1], 0.5 * a[2]);
    let d = b[0] - (c0 + c1 + c2);
    let e = b[1] - (c1 + 2.0 * c2);
    let g = b[2] - 2.0 * c2;
    [
        c0,
        c1,
        c2,
        10.0 * d - 4.0 * e + 0.5 * g,
        -15.0 * d + 7.0 * e - g,
        6.0 * d - 3.0 * e + 0.5 * g,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::Dual64;

    fn road() -> CosineSum {
        CosineSum::band_limited_random(0.003, 15.0, 65.0, 256, 7)
    }

    #[test]
    fn interpolant_matches_the_direct_sum() {
        let sum = road();
        let bound: f64 = sum.terms.iter().map(|c| c.amplitude).sum::<f64>();
        let g = GriddedSum::new(sum.clone());
        let (mut ez, mut ev) = (0.0f64, 0.0f64);
        for i in 0..20_000 {
            // Irregular times over 0–300 s and one negative stretch.
            let t = -5.0 + i as f64 * 0.015_270_3;
            let (z, zd) = g.eval(t);
            let (zr, zdr) = sum.eval(t);
            ez = ez.max((z - zr).abs());
            ev = ev.max((zd - zdr).abs());
        }
        eprintln!("max error z {ez:e} m, ż {ev:e} m/s, Σ A = {bound}");
        assert!(ez < 2e-10 * bound, "z error {ez:e} (Σ A = {bound})");
        assert!(ev < 2e-10 * bound * 65.0 * 10.0, "ż error {ev:e}");
        // The second derivative by dual numbers is the interpolant's, close to the sum's.
        let t = 12.345;
        let (_, a) = g.eval(Dual64::new(t, 1.0));
        let (_, ar) = sum.eval(Dual64::new(t, 1.0));
        assert!((a.eps - ar.eps).abs() < 1e-6 * bound * 65.0 * 65.0);
    }

    #[test]
    fn the_signal_does_not_depend_on_the_order_of_evaluation() {
        let times: Vec<f64> = (0..3000).map(|i| i as f64 * 0.0137).collect();
        let forward = GriddedSum::new(road());
        let a: Vec<_> = times.iter().map(|&t| forward.eval(t)).collect();
        // Backwards and jumping between far blocks, so every block is made again.
        let jumping = GriddedSum::new(road());
        let mut b = vec![(0.0, 0.0); times.len()];
        for (k, &t) in times.iter().enumerate().rev() {
            jumping.eval(t + 1e3);
            b[k] = jumping.eval(t);
        }
        assert_eq!(a, b);
    }

    #[test]
    fn nodes_at_block_edges_are_continuous() {
        let g = GriddedSum::new(road());
        let edge = BLOCK as f64 * g.spacing();
        let below = g.eval(edge * (1.0 - 1e-15));
        let at = g.eval(edge);
        // Within what the road moves over the 1e-15 relative step in time.
        let moved = 2.0 * edge * 1e-15 * at.1.abs();
        assert!((below.0 - at.0).abs() < 1e-15 + moved, "{below:?} {at:?}");
        assert!((below.1 - at.1).abs() < 1e-12);
    }

    #[test]
    fn block_nodes_match_the_direct_sums() {
        // The FMU's largest road (20 000 terms, the ISO road's band at 20 m/s): every 61st node
        // of two blocks against its direct sum, `ż` and `z̈` included. At a late block the
        // direct sum itself carries the rounding of its phases `ωᵢ·t` (at most ω_max·t·ε each).
        let sum = CosineSum::iso8608(3, 20.0, 0.011, 2.83, 20_000, 3);
        let bound: f64 = sum.terms.iter().map(|c| c.amplitude).sum::<f64>();
        let g = GriddedSum::new(sum);
        for block in [0, 3_000] {
            let made = g.make_block(block, vec![], &mut Cache::default());
            let mut worst = [0.0f64; 3];
            for k in (0..BLOCK).step_by(61) {
                let direct = g.node_values(&g.phasors_at(block * BLOCK as i64 + k as i64));
                for (q, w) in worst.iter_mut().enumerate() {
                    *w = w.max((made.intervals[k][q] * [1.0, 1.0, 2.0][q] - direct[q]).abs());
                }
            }
            let t_end = ((block + 1) * BLOCK as i64) as f64 * g.spacing();
            let phases = g.max_omega() * t_end * f64::EPSILON;
            eprintln!("block {block}: worst node errors {worst:?} (Σ A = {bound})");
            assert!(
                worst.iter().all(|w| *w < (1e-12 + phases) * bound),
                "{worst:?}"
            );
        }
    }
}
