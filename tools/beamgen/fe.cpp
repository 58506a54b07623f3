#include "fe.hpp"

#include <array>
#include <cmath>
#include <complex>
#include <stdexcept>

namespace beam {

Section laminate(const std::vector<Layer> &layers, double b, double kappa) {
  double h = 0;
  for (const auto &ly : layers) h += ly.t;
  Section s;
  double z0 = -h / 2;
  for (const auto &ly : layers) {
    const double z1 = z0 + ly.t;
    const Material &m = *ly.mat;
    s.A11 += b * m.Q11 * (z1 - z0);
    s.B11 += b / 2 * m.Q11 * (z1 * z1 - z0 * z0);
    s.D11 += b / 3 * m.Q11 * (z1 * z1 * z1 - z0 * z0 * z0);
    s.A55 += kappa * b * m.G13 * (z1 - z0);
    s.I1 += b * m.rho * (z1 - z0);
    s.I2 += b * m.rho * (z1 * z1 - z0 * z0) / 2;
    s.I3 += b * m.rho * (z1 * z1 * z1 - z0 * z0 * z0) / 3;
    z0 = z1;
  }
  return s;
}

// 4-point Gauss-Legendre on [0, 1]: exact for polynomials up to degree 7 (Nw^T Nw is degree 6).
static const std::array<double, 4> kGx = {
    0.5 - 0.5 * 0.8611363115940526, 0.5 - 0.5 * 0.3399810435848563,
    0.5 + 0.5 * 0.3399810435848563, 0.5 + 0.5 * 0.8611363115940526};
static const std::array<double, 4> kGw = {0.5 * 0.3478548451374538, 0.5 * 0.6521451548625461,
                                          0.5 * 0.6521451548625461, 0.5 * 0.3478548451374538};

Element::Element(const Section &s, double length) : l(length), sec(s) {
  if (!(l > 0) || !(s.D11 > 0) || !(s.A55 > 0))
    throw std::invalid_argument("element needs l > 0, D11 > 0, A55 > 0");
  phi = 12 * s.D11 / (s.A55 * l * l);
  // Unknowns c = [a0..a3 (w), l*b0..l*b2 (theta scaled by l)] in xi = x/l, for the scaled DOF
  // vector [w1, l th1, w2, l th2]. Static homogeneous equations, in dimensionless form:
  //   gamma = theta + w_x constant:   b1 + 2 a2 / l = 0,  b2 + 3 a3 / l = 0
  //   D11 theta_xx = A55 gamma:       (phi / 6) l b2 - l b0 - a1 = 0
  // plus the four nodal values. Solved once per unit DOF.
  Eigen::Matrix<double, 7, 7> S = Eigen::Matrix<double, 7, 7>::Zero();
  S(0, 5) = 1; S(0, 2) = 2;
  S(1, 6) = 1; S(1, 3) = 3;
  S(2, 6) = phi / 6; S(2, 4) = -1; S(2, 1) = -1;
  S(3, 0) = 1;                                         // w(0)
  S(4, 4) = 1;                                         // l theta(0)
  S(5, 0) = 1; S(5, 1) = 1; S(5, 2) = 1; S(5, 3) = 1;  // w(1)
  S(6, 4) = 1; S(6, 5) = 1; S(6, 6) = 1;               // l theta(1)
  Eigen::Matrix<double, 7, 4> rhs = Eigen::Matrix<double, 7, 4>::Zero();
  rhs.bottomRows<4>().setIdentity();
  const Eigen::Matrix<double, 7, 4> c =
      S.fullPivLu().solve(rhs) * Eigen::Vector4d(1, l, 1, l).asDiagonal();
  cw = c.topRows<4>();
  ct = c.bottomRows<3>() / l;
  Bgamma = ct.row(0) + cw.row(1) / l;
}

Eigen::RowVector4d Element::Nw(double xi) const {
  return cw.row(0) + xi * (cw.row(1) + xi * (cw.row(2) + xi * cw.row(3)));
}
Eigen::RowVector4d Element::Nt(double xi) const {
  return ct.row(0) + xi * (ct.row(1) + xi * ct.row(2));
}
Eigen::RowVector4d Element::dNt_dx(double xi) const {
  return (ct.row(1) + 2 * xi * ct.row(2)) / l;
}

Eigen::Matrix4d Element::mass() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  for (int g = 0; g < 4; ++g) {
    const auto nw = Nw(kGx[g]);
    const auto nt = Nt(kGx[g]);
    m += kGw[g] * l * (sec.I1 * nw.transpose() * nw + sec.I3 * nt.transpose() * nt);
  }
  return 0.5 * (m + m.transpose());
}

Eigen::Matrix4d Element::stiffness() const {
  Eigen::Matrix4d k = sec.A55 * l * Bgamma.transpose() * Bgamma;
  for (int g = 0; g < 4; ++g) {
    const auto dt = dNt_dx(kGx[g]);
    k += kGw[g] * l * sec.D11 * dt.transpose() * dt;
  }
  return 0.5 * (k + k.transpose());
}

Eigen::Vector4d Element::int_Nt() const {
  Eigen::RowVector4d s = Eigen::RowVector4d::Zero();
  for (int g = 0; g < 4; ++g) s += kGw[g] * l * Nt(kGx[g]);
  return s.transpose();
}

Eigen::Vector4d actuator_load(const Element &e, ActuatorForm form, double kappa, double b,
                              const Material &pzt, double t_core, double t_face) {
  if (form == ActuatorForm::ShearResultant) {
    // G55 = kappa b G13 d15 V (paper eq. 38) doing work on the element's constant shear strain.
    return kappa * b * pzt.G13 * pzt.d15 * e.l * e.Bgamma.transpose();
  }
  // Paper eq. 85 as printed (no width): G13 d15 h int(N_theta^T), h = (t_core + t_face) / 2.
  return pzt.G13 * pzt.d15 * 0.5 * (t_core + t_face) * e.int_Nt();
}

Eigen::RowVector4d sensor_row(const Element &e, double b, const Material &pzt, double G_sc) {
  const double e15 = pzt.G13 * pzt.d15;
  return G_sc * e15 * b * e.l * e.Bgamma;
}

void assemble(const Mesh &mesh, const std::vector<Element> &elem_of_section,
              Eigen::SparseMatrix<double> &M, Eigen::SparseMatrix<double> &K) {
  const int n = mesh.ndof();
  // M and K have one pattern: they are assembled together, as the real and imaginary parts of
  // one complex matrix (one pass of setFromTriplets instead of two; each part sums its
  // duplicates in the same order as a real assembly would).
  std::vector<Eigen::Triplet<std::complex<double>>> t;
  t.reserve(16 * static_cast<size_t>(mesh.ne));
  std::vector<Eigen::Matrix4d> me, ke;
  for (const auto &el : elem_of_section) {
    me.push_back(el.mass());
    ke.push_back(el.stiffness());
  }
  for (int e = 0; e < mesh.ne; ++e) {
    const int s = mesh.section_of[e];
    for (int i = 0; i < 4; ++i) {
      const int gi = mesh.gdof(e, i);
      if (gi < 0) continue;
      for (int j = 0; j < 4; ++j) {
        const int gj = mesh.gdof(e, j);
        if (gj < 0) continue;
        t.emplace_back(gi, gj, std::complex<double>(me[s](i, j), ke[s](i, j)));
      }
    }
  }
  Eigen::SparseMatrix<std::complex<double>> mk(n, n);
  mk.setFromTriplets(t.begin(), t.end());
  M = mk.real();
  K = mk.imag();
}

}  // namespace beam
