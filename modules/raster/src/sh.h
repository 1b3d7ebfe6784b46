// Real spherical harmonics of degree <= 3 in the 3DGS convention and their gradient.
#pragma once

namespace pugs::raster::internal {

constexpr double kShC0 = 0.28209479177387814;
constexpr double kShC1 = 0.4886025119029199;
constexpr double kShC2[5] = {1.0925484305920792, -1.0925484305920792, 0.31539156525252005,
                             -1.0925484305920792, 0.5462742152960396};
constexpr double kShC3[7] = {-0.5900435899266435, 2.890611442640554, -0.4570457994644658, 0.3731763325901154,
                             -0.4570457994644658, 1.445305721320277, -0.5900435899266435};

/// Basis values Y_0..Y_{(deg+1)^2 - 1} at unit direction (x, y, z).
template <typename T>
inline void ShBasis(int degree, T x, T y, T z, T* Y) {
  Y[0] = T(kShC0);
  if (degree < 1) return;
  Y[1] = T(-kShC1) * y;
  Y[2] = T(kShC1) * z;
  Y[3] = T(-kShC1) * x;
  if (degree < 2) return;
  const T xx = x * x, yy = y * y, zz = z * z, xy = x * y, yz = y * z, xz = x * z;
  Y[4] = T(kShC2[0]) * xy;
  Y[5] = T(kShC2[1]) * yz;
  Y[6] = T(kShC2[2]) * (2 * zz - xx - yy);
  Y[7] = T(kShC2[3]) * xz;
  Y[8] = T(kShC2[4]) * (xx - yy);
  if (degree < 3) return;
  Y[9] = T(kShC3[0]) * y * (3 * xx - yy);
  Y[10] = T(kShC3[1]) * xy * z;
  Y[11] = T(kShC3[2]) * y * (4 * zz - xx - yy);
  Y[12] = T(kShC3[3]) * z * (2 * zz - 3 * xx - 3 * yy);
  Y[13] = T(kShC3[4]) * x * (4 * zz - xx - yy);
  Y[14] = T(kShC3[5]) * z * (xx - yy);
  Y[15] = T(kShC3[6]) * x * (xx - 3 * yy);
}

/// d = sum_k w_k grad Y_k(x, y, z) (vector-Jacobian product of ShBasis).
template <typename T>
inline void ShBasisVjp(int degree, T x, T y, T z, const T* w, T* d) {
  d[0] = d[1] = d[2] = 0;
  if (degree < 1) return;
  d[0] += T(-kShC1) * w[3];
  d[1] += T(-kShC1) * w[1];
  d[2] += T(kShC1) * w[2];
  if (degree < 2) return;
  const T xx = x * x, yy = y * y, zz = z * z, xy = x * y, yz = y * z, xz = x * z;
  T c = T(kShC2[0]) * w[4];
  d[0] += c * y;
  d[1] += c * x;
  c = T(kShC2[1]) * w[5];
  d[1] += c * z;
  d[2] += c * y;
  c = T(kShC2[2]) * w[6];
  d[0] += -2 * c * x;
  d[1] += -2 * c * y;
  d[2] += 4 * c * z;
  c = T(kShC2[3]) * w[7];
  d[0] += c * z;
  d[2] += c * x;
  c = T(kShC2[4]) * w[8];
  d[0] += 2 * c * x;
  d[1] += -2 * c * y;
  if (degree < 3) return;
  c = T(kShC3[0]) * w[9];
  d[0] += c * 6 * xy;
  d[1] += c * (3 * xx - 3 * yy);
  c = T(kShC3[1]) * w[10];
  d[0] += c * yz;
  d[1] += c * xz;
  d[2] += c * xy;
  c = T(kShC3[2]) * w[11];
  d[0] += c * (-2 * xy);
  d[1] += c * (4 * zz - xx - 3 * yy);
  d[2] += c * 8 * yz;
  c = T(kShC3[3]) * w[12];
  d[0] += c * (-6 * xz);
  d[1] += c * (-6 * yz);
  d[2] += c * (6 * zz - 3 * xx - 3 * yy);
  c = T(kShC3[4]) * w[13];
  d[0] += c * (4 * zz - 3 * xx - yy);
  d[1] += c * (-2 * xy);
  d[2] += c * 8 * xz;
  c = T(kShC3[5]) * w[14];
  d[0] += c * 2 * xz;
  d[1] += c * (-2 * yz);
  d[2] += c * (xx - yy);
  c = T(kShC3[6]) * w[15];
  d[0] += c * (3 * xx - 3 * yy);
  d[1] += c * (-6 * xy);
}

}  // namespace pugs::raster::internal
