//! Literals and sums as the runtime computes them.

use nalgebra::DMatrix;
use proc_macro2::{Literal, TokenStream};
use quote::quote;

/// A float literal that parses back to the same `f64` (`{:?}` is the shortest round-trip form).
pub fn lit(v: f64) -> TokenStream {
    // An absent limit or sensor bound is infinite: a constant, not a literal.
    if v.is_infinite() {
        return if v > 0.0 {
            quote!(f64::INFINITY)
        } else {
            quote!(f64::NEG_INFINITY)
        };
    }
    signed(format!("{:?}", v.abs()), v.is_sign_negative(), || {
        Literal::f64_unsuffixed(v.abs())
    })
}

/// [`lit`] for an `f32` (the single-precision targets' constants).
pub fn lit_f32(x: f32) -> TokenStream {
    if x.is_infinite() {
        return if x > 0.0 {
            quote!(f32::INFINITY)
        } else {
            quote!(f32::NEG_INFINITY)
        };
    }
    signed(format!("{:?}", x.abs()), x.is_sign_negative(), || {
        Literal::f32_unsuffixed(x.abs())
    })
}

/// The literal `abs` (the `{:?}` text of a finite magnitude), negated when `negative`.
fn signed(abs: String, negative: bool, fallback: impl FnOnce() -> Literal) -> TokenStream {
    // `{:?}` of a finite float always has a `.` or an exponent, so it is a float literal; the
    // data were checked finite by `ControllerData::new` and the discretisation.
    let l: Literal = abs.parse().unwrap_or_else(|_| fallback());
    if negative {
        quote!(-#l)
    } else {
        quote!(#l)
    }
}

/// An index or a size as an unsuffixed literal.
pub fn idx(i: usize) -> Literal {
    Literal::usize_unsuffixed(i)
}

/// A left-associated sum `t0 + t1 + ...` (`0.0` when empty), as nalgebra's gemv forms it (first
/// term without a leading zero).
pub fn sum(terms: Vec<TokenStream>) -> TokenStream {
    let mut it = terms.into_iter();
    match it.next() {
        None => quote!(0.0),
        Some(first) => it.fold(first, |acc, t| quote!(#acc + #t)),
    }
}

/// `sum_j c_j v_j` in the order of j. `drop_zero`: skip exact-zero coefficients, only where every
/// `v_j` is known finite (dropping `0 * v` then changes at most the sign of a zero sum, while
/// `0 * inf` would be NaN); a coefficient 1 multiplies exactly and is kept as the bare factor.
pub fn lin(coefs: &[f64], vars: &[TokenStream], drop_zero: bool) -> TokenStream {
    let terms = coefs
        .iter()
        .zip(vars)
        .filter(|(c, _)| !(drop_zero && **c == 0.0))
        .map(|(c, v)| {
            if *c == 1.0 {
                quote!(#v)
            } else {
                let c = lit(*c);
                quote!(#c * #v)
            }
        })
        .collect();
    sum(terms)
}

/// The rows of a dynamic matrix applied to `vars` (finite factors: zeros dropped).
pub fn mat_rows(m: &DMatrix<f64>, vars: &[TokenStream]) -> Vec<TokenStream> {
    (0..m.nrows())
        .map(|i| {
            let coefs: Vec<f64> = (0..m.ncols()).map(|j| m[(i, j)]).collect();
            lin(&coefs, vars, true)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every literal parses back to the bits it was printed from, signs of zero included.
    #[test]
    fn literals_round_trip() {
        for v in [
            0.0,
            -0.0,
            1.0,
            -2.5e-300,
            1.0 / 3.0,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
        ] {
            let text = lit(v).to_string().replace(' ', "");
            let back: f64 = text.parse().unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{v:?} printed as {text}");
        }
        assert_eq!(
            lit(f64::NEG_INFINITY).to_string().replace(' ', ""),
            "f64::NEG_INFINITY"
        );
    }

    /// Zeros are dropped only when asked, ones kept bare, and the sum is left-associated.
    #[test]
    fn sums_keep_nalgebras_order() {
        let v = [quote!(a), quote!(b), quote!(c)];
        assert_eq!(lin(&[0.0, 1.0, 2.0], &v, true).to_string(), "b + 2.0 * c");
        assert_eq!(
            lin(&[0.0, 1.0, 2.0], &v, false).to_string(),
            "0.0 * a + b + 2.0 * c"
        );
        assert_eq!(lin(&[0.0; 3], &v, true).to_string(), "0.0");
    }
}
