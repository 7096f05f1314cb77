//! Compensated (Neumaier) summation, so sums of fluid contents over thousands of pores
//! keep their value to rounding of the result rather than accumulating one rounding error
//! per term.

/// A running sum with Neumaier's compensation term.
#[derive(Clone, Copy, Debug, Default)]
pub struct CompensatedSum {
    sum: f64,
    compensation: f64,
}

impl CompensatedSum {
    /// Add one term.
    #[inline]
    pub fn add(&mut self, x: f64) {
        let t = self.sum + x;
        if self.sum.abs() >= x.abs() {
            self.compensation += (self.sum - t) + x;
        } else {
            self.compensation += (x - t) + self.sum;
        }
        self.sum = t;
    }

    /// The compensated value of the sum.
    #[inline]
    pub fn value(&self) -> f64 {
        self.sum + self.compensation
    }
}

/// Compensated sum of a slice.
pub fn compensated_sum(values: &[f64]) -> f64 {
    let mut s = CompensatedSum::default();
    for &v in values {
        s.add(v);
    }
    s.value()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compensated_sum_recovers_terms_lost_by_naive_summation() {
        // 1 + 1e-16 (×10) − 1: naive summation loses every small term.
        let mut values = vec![1.0];
        values.extend(std::iter::repeat_n(1e-16, 10));
        values.push(-1.0);
        let naive: f64 = values.iter().sum();
        assert_eq!(naive, 0.0);
        assert!((compensated_sum(&values) - 1e-15).abs() < 1e-30);
    }
}
