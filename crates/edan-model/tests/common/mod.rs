//! Shared test helpers: the packaged model and a small deterministic generator.
#![allow(dead_code)]

use edan_model::{Model, edan};

/// xorshift64*: deterministic, dependency-free random numbers for property tests.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    pub fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (x >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
    /// A configuration within the joint limits (continuous joints in [−π, π]).
    pub fn config(&mut self, model: &Model) -> Vec<f64> {
        model
            .joints
            .iter()
            .skip(1)
            .map(|j| {
                let (lo, hi) = if j.lower.is_finite() && j.upper.is_finite() { (j.lower, j.upper) } else { (-3.0, 3.0) };
                self.uniform(lo, hi)
            })
            .collect()
    }
    pub fn vector(&mut self, n: usize, amp: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(-amp, amp)).collect()
    }
}

pub fn arm() -> Model {
    Model::from_urdf_file_with(edan::default_urdf_path().unwrap(), &edan::arm_options()).expect("packaged URDF loads")
}

pub fn whole() -> Model {
    Model::from_urdf_file_with(edan::default_urdf_path().unwrap(), &edan::whole_body_options()).expect("packaged URDF loads")
}

pub fn axpy(x: &[f64], a: f64, d: &[f64]) -> Vec<f64> {
    x.iter().zip(d).map(|(x, d)| x + a * d).collect()
}
