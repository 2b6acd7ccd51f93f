// Statistics for seeded tests: chi-square p-values, normal quantiles, multiple-test corrections.
#pragma once
#include <cmath>
#include <vector>

namespace restir::test {

/// Regularised upper incomplete gamma Q(a, x) (series for x < a + 1, continued fraction otherwise).
inline double gammaQ(double a, double x) {
  if (x <= 0) return 1.0;
  double gln = std::lgamma(a);
  if (x < a + 1) {
    double sum = 1.0 / a, del = sum, ap = a;
    for (int n = 0; n < 10000; ++n) {
      ap += 1;
      del *= x / ap;
      sum += del;
      if (std::fabs(del) < std::fabs(sum) * 1e-15) break;
    }
    return 1.0 - sum * std::exp(-x + a * std::log(x) - gln);
  }
  double b = x + 1 - a, c = 1e300, d = 1 / b, h = d;
  for (int i = 1; i < 10000; ++i) {
    double an = -i * (i - a);
    b += 2;
    d = an * d + b;
    if (std::fabs(d) < 1e-300) d = 1e-300;
    c = b + an / c;
    if (std::fabs(c) < 1e-300) c = 1e-300;
    d = 1 / d;
    double del = d * c;
    h *= del;
    if (std::fabs(del - 1) < 1e-15) break;
  }
  return std::exp(-x + a * std::log(x) - gln) * h;
}

/// Pearson chi-square test of observed counts against expected probabilities. Cells with an
/// expected count below 5 are pooled (pbrt-v4's practice). Returns the p-value.
inline double chiSquarePValue(const std::vector<double>& observed, const std::vector<double>& probability, double n) {
  double chi2 = 0, pooledObs = 0, pooledExp = 0;
  int dof = -1;
  for (size_t i = 0; i < observed.size(); ++i) {
    double e = probability[i] * n;
    if (e < 5) {
      pooledObs += observed[i];
      pooledExp += e;
      if (e == 0 && observed[i] > 0) return 0.0;  // a sample where the density is zero
      continue;
    }
    chi2 += (observed[i] - e) * (observed[i] - e) / e;
    ++dof;
  }
  if (pooledExp >= 5) {
    chi2 += (pooledObs - pooledExp) * (pooledObs - pooledExp) / pooledExp;
    ++dof;
  } else if (pooledExp > 0 || pooledObs > 0) {
    // Too little mass to test on its own: merge it into the statistic's last cell count.
    chi2 += pooledExp > 0 ? (pooledObs - pooledExp) * (pooledObs - pooledExp) / std::max(pooledExp, 1.0) : pooledObs;
  }
  if (dof < 1) return 1.0;
  return gammaQ(0.5 * dof, 0.5 * chi2);
}

/// Šidák-corrected per-test significance for an overall level alpha over m tests.
inline double sidak(double alpha, int m) { return 1.0 - std::pow(1.0 - alpha, 1.0 / m); }

/// Standard normal quantile (Acklam's rational approximation, relative error < 1.2e-9).
inline double normalQuantile(double p) {
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,  -2.759285104469687e+02,
                             1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                             6.680131188771972e+01, -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                             -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                             3.754408661907416e+00};
  double q, r;
  if (p < 0.02425) {
    q = std::sqrt(-2 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  if (p > 1 - 0.02425) return -normalQuantile(1 - p);
  q = p - 0.5;
  r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

/// Student-t quantile with nu degrees of freedom (Cornish-Fisher expansion about the normal
/// quantile; relative error below 1e-3 for nu >= 30).
inline double studentQuantile(double p, double nu) {
  double z = normalQuantile(p), z3 = z * z * z, z5 = z3 * z * z, z7 = z5 * z * z;
  return z + (z3 + z) / (4 * nu) + (5 * z5 + 16 * z3 + 3 * z) / (96 * nu * nu) +
         (3 * z7 + 19 * z5 + 17 * z3 - 15 * z) / (384 * nu * nu * nu);
}

/// Two-sided t threshold for m simultaneous tests at overall level alpha (Šidák).
inline double tThreshold(double alpha, int m, double nu) { return studentQuantile(1.0 - 0.5 * sidak(alpha, m), nu); }

/// Two-sided z threshold for m simultaneous tests at overall level alpha (Šidák).
inline double zThreshold(double alpha, int m) { return normalQuantile(1.0 - 0.5 * sidak(alpha, m)); }

}  // namespace restir::test
