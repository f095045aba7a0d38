//! Block averaging over time: error bars for every profile and scalar.
//!
//! Samples of a set of raw channels (sums that are additive over samples,
//! such as Σm, Σm u or Σ f l per bin) are summed into consecutive blocks of
//! equal length. A derived quantity (a ratio, a derivative, a fit) is
//! evaluated on the grand total for its value and on blocks for its error:
//! the standard error of the block values, `sd / √n_blocks`.
//!
//! Blocks only make the error meaningful when they are longer than the
//! correlation time, so neither the block length nor the level used is
//! fixed in advance. Whenever `2 · max_blocks` blocks are complete,
//! neighbours are merged pairwise and the block length doubles, so between
//! `max_blocks` and `2 · max_blocks − 1` finest blocks are kept. The error
//! then comes from a Flyvbjerg–Petersen blocking analysis (J. Chem. Phys.
//! 91, 461, 1989; [`blocking_error`]): the standard error is computed at
//! each level of pairwise merging that keeps at least [`MIN_BLOCKS`]
//! blocks, it grows with the block length while blocks are correlated and
//! levels off once they are not, and the first level where it stops growing
//! (within the statistical spread of the estimate) gives the error; when it
//! never levels off, the coarsest level's (still an underestimate: the run
//! is too short for its correlation time). The finest block length is
//! reported with every output.

/// Fewest blocks a level of the blocking analysis may have: the standard
/// error of n blocks is itself uncertain by ≈ 1/√(2(n − 1)), 27 % at 8.
pub const MIN_BLOCKS: usize = 8;

/// The Flyvbjerg–Petersen choice among the standard errors `se[l]` of
/// successive blocking levels (block length doubling, `n[l]` blocks):
/// the first level whose next level is not larger by more than the next
/// estimate's own spread `se[l+1] / √(2(n[l+1] − 1))`, taking the larger
/// of the two; without such a plateau, the coarsest level. Returns the
/// error and whether a plateau was found. NaN levels are skipped.
pub fn blocking_error(se: &[f64], n: &[usize]) -> (f64, bool) {
    let lv: Vec<(f64, usize)> = se
        .iter()
        .zip(n)
        .filter(|(e, _)| e.is_finite())
        .map(|(&e, &k)| (e, k))
        .collect();
    match lv.len() {
        0 => return (f64::NAN, false),
        1 => return (lv[0].0, false),
        _ => {}
    }
    for w in lv.windows(2) {
        let ((a, _), (b, nb)) = (w[0], w[1]);
        let spread = b / (2.0 * (nb as f64 - 1.0).max(1.0)).sqrt();
        if b - a <= spread {
            return (a.max(b), true);
        }
    }
    (lv[lv.len() - 1].0, false)
}

/// Running sums of raw channels, per block and in total.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Blocks {
    /// Number of raw channels.
    pub channels: usize,
    /// Fewest complete blocks kept once there are enough samples (merging
    /// keeps between `max_blocks` and `2 · max_blocks − 1`).
    pub max_blocks: usize,
    /// Samples per block now.
    pub block_len: u64,
    /// Sums of the block in progress.
    pub current: Vec<f64>,
    /// Samples in the block in progress.
    pub current_n: u64,
    /// Sums of every complete block.
    pub done: Vec<Vec<f64>>,
    /// Sums over every sample.
    pub total: Vec<f64>,
    /// Samples in total.
    pub total_n: u64,
}

/// A value with its block-averaging standard error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Value on all samples.
    pub value: f64,
    /// Standard error of the block values (NaN with fewer than 2 blocks).
    pub error: f64,
}

impl Blocks {
    /// Blocks of `channels` raw sums, merged to keep about `max_blocks` blocks.
    pub fn new(channels: usize, max_blocks: usize) -> Self {
        Self {
            channels,
            max_blocks: max_blocks.max(2),
            block_len: 1,
            current: vec![0.0; channels],
            current_n: 0,
            done: Vec::new(),
            total: vec![0.0; channels],
            total_n: 0,
        }
    }

    /// Change the number of channels (only before the first sample).
    pub fn resize(&mut self, channels: usize) {
        assert_eq!(self.total_n, 0, "resize after sampling");
        self.channels = channels;
        self.current = vec![0.0; channels];
        self.total = vec![0.0; channels];
    }

    /// The sums of the sample in progress: add the sample's raw values here,
    /// then call [`Blocks::end_sample`].
    pub fn sample_mut(&mut self) -> &mut [f64] {
        &mut self.current
    }

    /// Close one sample (the values were added through `sample_mut`).
    pub fn end_sample(&mut self) {
        self.current_n += 1;
        self.total_n += 1;
        if self.current_n < self.block_len {
            return;
        }
        for (t, c) in self.total.iter_mut().zip(&self.current) {
            *t += c;
        }
        let full = std::mem::replace(&mut self.current, vec![0.0; self.channels]);
        self.done.push(full);
        self.current_n = 0;
        if self.done.len() >= 2 * self.max_blocks {
            let old = std::mem::take(&mut self.done);
            for pair in old.chunks(2) {
                let mut m = pair[0].clone();
                if let Some(b) = pair.get(1) {
                    for (x, y) in m.iter_mut().zip(b) {
                        *x += y;
                    }
                }
                self.done.push(m);
            }
            self.block_len *= 2;
        }
    }

    /// Sums over all samples, including the block in progress, and their count.
    pub fn totals(&self) -> (Vec<f64>, u64) {
        let mut t = self.total.clone();
        for (x, c) in t.iter_mut().zip(&self.current) {
            *x += c;
        }
        (t, self.total_n)
    }

    /// Evaluate a derived vector `f(sums, samples)` on all samples, and on
    /// the complete blocks at each blocking level (the finest, then
    /// neighbours merged pairwise while at least [`MIN_BLOCKS`] remain);
    /// return the values with their errors from the blocking analysis
    /// ([`blocking_error`], component by component).
    pub fn estimate<F>(&self, f: F) -> Vec<Estimate>
    where
        F: Fn(&[f64], u64) -> Vec<f64>,
    {
        self.estimate_flagged(f).into_iter().map(|e| e.0).collect()
    }

    /// As [`Blocks::estimate`], each value with whether the blocking
    /// analysis found its plateau (`false`: the error levels never off, the
    /// blocks are not decorrelated — or there were too few blocks to tell —
    /// and the error is a lower bound).
    pub fn estimate_flagged<F>(&self, f: F) -> Vec<(Estimate, bool)>
    where
        F: Fn(&[f64], u64) -> Vec<f64>,
    {
        let (t, n) = self.totals();
        let value = f(&t, n);
        let mut ses: Vec<Vec<f64>> = Vec::new();
        let mut counts: Vec<usize> = Vec::new();
        let mut level: Vec<Vec<f64>> = self.done.clone();
        let mut len = self.block_len;
        loop {
            let per_block: Vec<Vec<f64>> = level.iter().map(|b| f(b, len)).collect();
            ses.push(
                (0..value.len())
                    .map(|k| standard_error(per_block.iter().map(|b| b[k])))
                    .collect(),
            );
            counts.push(level.len());
            if level.len() / 2 < MIN_BLOCKS {
                break;
            }
            level = level
                .chunks_exact(2)
                .map(|p| p[0].iter().zip(&p[1]).map(|(a, b)| a + b).collect())
                .collect();
            len *= 2;
        }
        value
            .iter()
            .enumerate()
            .map(|(k, &v)| {
                let se: Vec<f64> = ses.iter().map(|s| s[k]).collect();
                let (error, plateau) = blocking_error(&se, &counts);
                (Estimate { value: v, error }, plateau)
            })
            .collect()
    }
}

/// Standard error `sd / √n` of the finite values among `xs` (NaN if fewer than 2).
pub fn standard_error(xs: impl Iterator<Item = f64>) -> f64 {
    let (mut n, mut s, mut s2) = (0.0, 0.0, 0.0);
    for x in xs.filter(|x| x.is_finite()) {
        n += 1.0;
        s += x;
        s2 += x * x;
    }
    if n < 2.0 {
        return f64::NAN;
    }
    let mean = s / n;
    let var = ((s2 - n * mean * mean) / (n - 1.0)).max(0.0);
    (var / n).sqrt()
}

/// Block-average a time series of scalars: the mean of all values, and its
/// error from the blocking analysis ([`blocking_error`]) over block lengths
/// 1, 2, 4, … while at least `min_blocks` (and [`MIN_BLOCKS`]) blocks
/// remain; also the block length chosen.
pub fn block_average(xs: &[f64], min_blocks: usize) -> (Estimate, usize) {
    let n = xs.len();
    let mean = xs.iter().sum::<f64>() / n.max(1) as f64;
    let floor = min_blocks.max(MIN_BLOCKS).min(n.max(2));
    let (mut se, mut counts, mut lens) = (Vec::new(), Vec::new(), Vec::new());
    let mut level: Vec<f64> = xs.to_vec();
    let mut len = 1;
    loop {
        se.push(standard_error(level.iter().copied()));
        counts.push(level.len());
        lens.push(len);
        if level.len() / 2 < floor {
            break;
        }
        level = level.chunks_exact(2).map(|p| 0.5 * (p[0] + p[1])).collect();
        len *= 2;
    }
    let (err, _) = blocking_error(&se, &counts);
    let chosen = se.iter().position(|&e| e == err).map_or(len, |k| lens[k]);
    (
        Estimate {
            value: mean,
            error: err,
        },
        chosen,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// AR(1) noise x_t = a x_{t−1} + ε with a = 0.99 (correlation time
    /// ≈ 100 samples): the true standard error of the mean is
    /// sd_ε/(1 − a)/√n; a naive error over single samples is
    /// √((1 + a)/(1 − a)) ≈ 14 times too small. The blocking analysis must
    /// find it within a factor 2 in each of 3 series (by the time series
    /// and through `Blocks`), and within 30 % on average over the 6: an
    /// error from ≥ 8 blocks is itself uncertain by ≈ 27 %, by
    /// 27 %/√6 ≈ 11 % on the mean, so 30 % also allows the blocking's bias
    /// (the plateau is reached at blocks of a few correlation times).
    #[test]
    fn blocking_finds_the_error_of_correlated_noise() {
        let a = 0.99;
        let n = 1 << 17;
        let mut state = 12345u64;
        let mut uniform = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let mut ratios = Vec::new();
        for _ in 0..3 {
            let mut x = 0.0;
            let xs: Vec<f64> = (0..n)
                .map(|_| {
                    let g = (-2.0 * uniform().ln()).sqrt()
                        * (2.0 * std::f64::consts::PI * uniform()).cos();
                    x = a * x + g;
                    x
                })
                .collect();
            let truth = 1.0 / (1.0 - a) / (n as f64).sqrt();
            let (e, len) = block_average(&xs, 8);
            let naive = standard_error(xs.iter().copied());
            assert!(naive < 0.15 * truth, "naive {naive} truth {truth}");
            // the same through Blocks (finest blocks of 64 samples at most 127 kept)
            let mut b = Blocks::new(1, 64);
            for v in &xs {
                b.sample_mut()[0] += v;
                b.end_sample();
            }
            let eb = b.estimate(|s, k| vec![s[0] / k as f64])[0].error;
            ratios.push(e.error / truth);
            ratios.push(eb / truth);
            assert!(len >= 128, "block length {len}");
        }
        let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
        eprintln!("error / truth: {ratios:?}");
        assert!((mean - 1.0).abs() < 0.3, "error / truth: {ratios:?}");
        for r in &ratios {
            assert!(*r > 0.5 && *r < 2.0, "error / truth: {ratios:?}");
        }
    }
}
