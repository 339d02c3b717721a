//! Seeded random matrices for the tests. A self-contained SplitMix64 keeps the tests reproducible
//! across toolchains and free of the `rand` API churn; statistical quality is irrelevant here.

use nalgebra::DMatrix;

pub(crate) struct Rng(u64);

impl Rng {
    pub(crate) fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xD1B5_4A32_D192_ED03)
    }

    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [-1, 1).
    pub(crate) fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }

    /// Uniform integer in lo..=hi.
    pub(crate) fn int(&mut self, lo: usize, hi: usize) -> usize {
        lo + (self.next_u64() % (hi - lo + 1) as u64) as usize
    }

    pub(crate) fn matrix(&mut self, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| self.uniform())
    }

    /// Generic matrix of exact rank k (a product of random r x k and k x c factors).
    pub(crate) fn matrix_of_rank(&mut self, r: usize, c: usize, k: usize) -> DMatrix<f64> {
        self.matrix(r, k) * self.matrix(k, c)
    }

    /// Random orthogonal matrix (Q factor of a random square matrix).
    pub(crate) fn orthogonal(&mut self, n: usize) -> DMatrix<f64> {
        self.matrix(n, n).qr().q()
    }

    /// Random matrix shifted so that its spectral abscissa is exactly `-margin`.
    pub(crate) fn hurwitz(&mut self, n: usize, margin: f64) -> DMatrix<f64> {
        let a = self.matrix(n, n) * 2.0;
        let alpha = crate::numeric::eig::spectral_abscissa(&a).unwrap();
        a - DMatrix::identity(n, n) * (alpha + margin)
    }
}
