//! A latency histogram of fixed size: 1 us bins up to [`LatencyHistogram::RANGE_US`], the
//! exact maximum beside them, so that p50/p99 over any number of frames cost no allocation
//! per frame (issue 14 items 3 and 7).

use serde::Serialize;

/// Counts of latencies in 1 us bins.
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    bins: Vec<u64>,
    above: u64,
    count: u64,
    max_ns: u64,
    sum_ns: u128,
}

/// A histogram's summary, us.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LatencySummary {
    pub count: u64,
    /// Median, us (upper edge of its 1 us bin).
    pub p50_us: f64,
    /// 99th percentile, us (upper edge of its bin; the maximum if above the range).
    pub p99_us: f64,
    /// 99.9th percentile, us.
    pub p999_us: f64,
    pub max_us: f64,
    pub mean_us: f64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHistogram {
    /// Latencies above this land in one overflow bin (the maximum stays exact), us.
    pub const RANGE_US: usize = 100_000;

    /// An empty histogram.
    pub fn new() -> Self {
        LatencyHistogram {
            bins: vec![0; Self::RANGE_US],
            above: 0,
            count: 0,
            max_ns: 0,
            sum_ns: 0,
        }
    }

    /// Count one latency, ns.
    pub fn record_ns(&mut self, ns: u64) {
        let us = (ns / 1000) as usize;
        match self.bins.get_mut(us) {
            Some(b) => *b += 1,
            None => self.above += 1,
        }
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
        self.sum_ns += ns as u128;
    }

    /// Number of latencies counted.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The `q` quantile (0 < q <= 1), us: the upper edge of the bin holding it.
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((q * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0;
        for (k, b) in self.bins.iter().enumerate() {
            seen += b;
            if seen >= rank {
                return ((k + 1) as f64).min(self.max_ns as f64 / 1000.0);
            }
        }
        self.max_ns as f64 / 1000.0
    }

    /// p50, p99, p99.9, max and mean.
    pub fn summary(&self) -> LatencySummary {
        LatencySummary {
            count: self.count,
            p50_us: self.quantile_us(0.5),
            p99_us: self.quantile_us(0.99),
            p999_us: self.quantile_us(0.999),
            max_us: self.max_ns as f64 / 1000.0,
            mean_us: if self.count == 0 {
                0.0
            } else {
                self.sum_ns as f64 / self.count as f64 / 1000.0
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_a_known_set() {
        // 1..=1000 us: the median is 500 us, p99 990 us; bins are 1 us wide, so the upper
        // edge of the bin of k us (k us lies in [k, k+1)) is k + 1.
        let mut h = LatencyHistogram::new();
        for us in 1..=1000u64 {
            h.record_ns(us * 1000);
        }
        let s = h.summary();
        assert_eq!(s.count, 1000);
        assert_eq!(s.p50_us, 501.0);
        assert_eq!(s.p99_us, 991.0);
        assert_eq!(s.max_us, 1000.0);
        assert!((s.mean_us - 500.5).abs() < 1e-12);
        h.record_ns(5_000_000_000);
        assert_eq!(h.summary().max_us, 5e6);
    }
}
