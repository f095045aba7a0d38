//! Block averaging over time: error bars for every profile and scalar.
//!
//! Samples of a set of raw channels (sums that are additive over samples,
//! such as Σm, Σm u or Σ f l per bin) are summed into consecutive blocks of
//! equal length. A derived quantity (a ratio, a derivative, a fit) is
//! evaluated on the grand total for its value and on each complete block for
//! its error: the standard error of the block values, `sd / √n_blocks`.
//! Blocks only make the error meaningful when they are longer than the
//! correlation time, so the block length is not fixed in advance: whenever
//! `2 · max_blocks` blocks are complete, neighbours are merged pairwise and
//! the block length doubles. The block length is reported with every output.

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

    /// Evaluate a derived vector `f(sums, samples)` on all samples and on
    /// each complete block; return the values with their standard errors.
    pub fn estimate<F>(&self, f: F) -> Vec<Estimate>
    where
        F: Fn(&[f64], u64) -> Vec<f64>,
    {
        let (t, n) = self.totals();
        let value = f(&t, n);
        let per_block: Vec<Vec<f64>> = self.done.iter().map(|b| f(b, self.block_len)).collect();
        value
            .iter()
            .enumerate()
            .map(|(k, &v)| Estimate {
                value: v,
                error: standard_error(per_block.iter().map(|b| b[k])),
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

/// Block-average a time series of scalars: the mean of all values, and the
/// standard error of the means of about `max_blocks` equal blocks; also the
/// block length used.
pub fn block_average(xs: &[f64], max_blocks: usize) -> (Estimate, usize) {
    let n = xs.len();
    let mean = xs.iter().sum::<f64>() / n.max(1) as f64;
    let nb = max_blocks.max(2).min(n.max(1));
    let len = (n / nb).max(1);
    let err = standard_error(
        xs.chunks(len)
            .filter(|c| c.len() == len)
            .map(|c| c.iter().sum::<f64>() / len as f64),
    );
    (
        Estimate {
            value: mean,
            error: err,
        },
        len,
    )
}
