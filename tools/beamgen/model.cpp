#include "model.hpp"

#include <Eigen/SparseCholesky>
#include <Spectra/SymEigsSolver.h>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace beam {

BeamModel build_beam(const Config &c) {
  BeamModel m;
  const double l = c.element_length();
  m.mesh.ne = c.elements;
  m.mesh.l = l;
  m.mesh.section_of.assign(c.elements, 0);
  m.section_names = {"foam", "piezo"};
  m.sections = {laminate({{&c.face, c.t_face}, {&c.foam, c.t_core}, {&c.face, c.t_face}}, c.width, c.kappa),
                laminate({{&c.face, c.t_face}, {&c.piezo, c.t_core}, {&c.face, c.t_face}}, c.width, c.kappa)};
  for (const auto *set : {&c.actuators, &c.sensors})
    for (const auto &p : *set)
      for (int e = p.first; e <= p.last; ++e) m.mesh.section_of[e] = 1;
  for (const auto &s : m.sections) m.elements.emplace_back(s, l);
  assemble(m.mesh, m.elements, m.M, m.K);

  const int n = m.mesh.ndof();
  const Element &pz = m.elements[1];
  m.g = Eigen::MatrixXd::Zero(n, c.actuators.size());
  for (size_t a = 0; a < c.actuators.size(); ++a) {
    const Eigen::Vector4d ge = actuator_load(pz, c.act_form, c.kappa, c.width, c.piezo, c.t_core, c.t_face);
    for (int e = c.actuators[a].first; e <= c.actuators[a].last; ++e)
      for (int j = 0; j < 4; ++j)
        if (m.mesh.gdof(e, j) >= 0) m.g(m.mesh.gdof(e, j), a) += ge(j);
  }
  // Electrodes of a multi-element patch are connected: charges (and currents) add.
  m.bs = Eigen::MatrixXd::Zero(c.sensors.size(), n);
  for (size_t s = 0; s < c.sensors.size(); ++s) {
    const Eigen::RowVector4d be = sensor_row(pz, c.width, c.piezo, c.signal_gain);
    for (int e = c.sensors[s].first; e <= c.sensors[s].last; ++e)
      for (int j = 0; j < 4; ++j)
        if (m.mesh.gdof(e, j) >= 0) m.bs(s, m.mesh.gdof(e, j)) += be(j);
  }
  m.f = Eigen::VectorXd::Zero(n);
  m.f(m.mesh.tip_w()) = 1.0;
  return m;
}

namespace {

using SpMat = Eigen::SparseMatrix<double>;
// Natural ordering: K and M are banded (2x2 node blocks, tridiagonal over the nodes), so their
// Cholesky factors have no fill and no reordering can do better.
using BandLDLT = Eigen::SimplicialLDLT<SpMat, Eigen::Lower, Eigen::NaturalOrdering<int>>;
using BandLLT = Eigen::SimplicialLLT<SpMat, Eigen::Lower, Eigen::NaturalOrdering<int>>;

// Shift-invert at sigma = 0 in standard form: with M = L L^T, K phi = lambda M phi becomes
// (L^T K^-1 L) psi = psi / lambda, psi = L^T phi. Spectra's Lanczos then needs no products with
// M for its inner products (the generalised mode's B-inner products were half the run time),
// and the eigenvectors phi = L^-T psi come out M-orthonormal.
class InverseStiffnessOp {
 public:
  using Scalar = double;
  InverseStiffnessOp(const BandLDLT &k, const SpMat &L) : k_(k), L_(L), t_(L.rows()) {}
  Eigen::Index rows() const { return L_.rows(); }
  Eigen::Index cols() const { return L_.cols(); }
  void perform_op(const double *x_in, double *y_out) const {
    const Eigen::Map<const Eigen::VectorXd> x(x_in, L_.rows());
    Eigen::Map<Eigen::VectorXd> y(y_out, L_.rows());
    t_.noalias() = L_ * x;
    t_ = k_.solve(t_);
    y.noalias() = L_.transpose() * t_;
  }

 private:
  const BandLDLT &k_;
  const SpMat &L_;
  mutable Eigen::VectorXd t_;
};

}  // namespace

static void normalise_signs(Eigen::MatrixXd &T, int tip) {
  for (int j = 0; j < T.cols(); ++j) {
    Eigen::Index imax;
    T.col(j).cwiseAbs().maxCoeff(&imax);
    const double ref = std::fabs(T(tip, j)) > 1e-9 * std::fabs(T(imax, j)) ? T(tip, j) : T(imax, j);
    if (ref < 0) T.col(j) = -T.col(j);
  }
}

void solve_modes(BeamModel &m, int nev, bool dense) {
  const int n = m.mesh.ndof();
  if (dense) {
    const Eigen::MatrixXd Kd(m.K), Md(m.M);
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(Kd, Md);
    if (es.info() != Eigen::Success) throw std::runtime_error("dense generalized eigensolver failed");
    m.omega2 = es.eigenvalues();
    m.T = es.eigenvectors().leftCols(nev);  // Eigen normalises V^T M V = I
    m.all_frequencies = true;
  } else {
    if (nev >= n) throw std::runtime_error("sparse eigensolver needs fewer modes than DOF");
    const BandLDLT kf(m.K);
    const BandLLT mf(m.M);
    if (kf.info() != Eigen::Success || mf.info() != Eigen::Success)
      throw std::runtime_error("sparse eigensolver: K or M is singular (the mesh is not restrained?)");
    const SpMat L = mf.matrixL();
    InverseStiffnessOp op(kf, L);
    const int ncv = std::min(n, std::max(2 * nev + 1, nev + 15));
    Spectra::SymEigsSolver<InverseStiffnessOp> es(op, nev, ncv);
    es.init();
    es.compute(Spectra::SortRule::LargestAlge, 1000, 1e-12, Spectra::SortRule::LargestAlge);
    if (es.info() != Spectra::CompInfo::Successful)
      throw std::runtime_error("sparse eigensolver (Spectra shift-invert) did not converge");
    const Eigen::VectorXd ev = es.eigenvalues().cwiseInverse();  // largest 1/lambda first
    const Eigen::MatrixXd evec = mf.matrixU().solve(es.eigenvectors());
    std::vector<int> order(ev.size());
    for (int i = 0; i < ev.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](int a, int b) { return ev(a) < ev(b); });
    m.omega2.resize(ev.size());
    m.T.resize(n, ev.size());
    for (int i = 0; i < ev.size(); ++i) {
      m.omega2(i) = ev(order[i]);
      m.T.col(i) = evec.col(order[i]);
    }
    // M-orthonormal up to the round-off of the solves; renormalise to be exact.
    for (int j = 0; j < m.T.cols(); ++j) m.T.col(j) /= std::sqrt(m.T.col(j).dot(m.M * m.T.col(j)));
    m.all_frequencies = false;
  }
  for (int i = 0; i < m.omega2.size(); ++i)
    if (!(m.omega2(i) > 0)) throw std::runtime_error("non-positive eigenvalue: the mesh is not restrained");
  normalise_signs(m.T, m.mesh.tip_w());
}

StateSpace reduce(const BeamModel &m, const Config &c, int modes) {
  const int r = modes > 0 ? modes : c.modes;
  StateSpace ss;
  if (c.siso) {
    ss.act_idx = {c.siso_actuator};
    ss.sens_idx = {c.siso_sensor};
  } else {
    for (size_t i = 0; i < c.actuators.size(); ++i) ss.act_idx.push_back(static_cast<int>(i));
    for (size_t i = 0; i < c.sensors.size(); ++i) ss.sens_idx.push_back(static_cast<int>(i));
  }
  const int mi = static_cast<int>(ss.act_idx.size()), p = static_cast<int>(ss.sens_idx.size());
  const Eigen::MatrixXd Tr = m.T.leftCols(r);
  ss.omega = m.omega2.head(r).cwiseSqrt();
  ss.zeta.resize(r);
  Eigen::MatrixXd Kr = Eigen::MatrixXd::Zero(r, r), Cr = Eigen::MatrixXd::Zero(r, r);
  for (int i = 0; i < r; ++i) {
    Kr(i, i) = m.omega2(i);
    Cr(i, i) = c.alpha + c.beta * m.omega2(i);
    ss.zeta(i) = Cr(i, i) / (2 * ss.omega(i));
  }
  const int n = 2 * r;
  ss.A = Eigen::MatrixXd::Zero(n, n);
  ss.A.topRightCorner(r, r).setIdentity();
  ss.A.bottomLeftCorner(r, r) = -Kr;
  ss.A.bottomRightCorner(r, r) = -Cr;
  ss.B = Eigen::MatrixXd::Zero(n, mi);
  for (int j = 0; j < mi; ++j) ss.B.col(j).tail(r) = Tr.transpose() * m.g.col(ss.act_idx[j]);
  ss.E = Eigen::MatrixXd::Zero(n, 1);
  ss.E.col(0).tail(r) = Tr.transpose() * m.f;
  ss.C = Eigen::MatrixXd::Zero(p, n);
  for (int i = 0; i < p; ++i) ss.C.row(i).tail(r) = m.bs.row(ss.sens_idx[i]) * Tr;
  return ss;
}

Eigen::VectorXd cantilever_frequencies_hz(const Section &s, double length, int ne, int nmodes) {
  BeamModel m;
  m.mesh.ne = ne;
  m.mesh.l = length / ne;
  m.mesh.section_of.assign(ne, 0);
  m.elements.emplace_back(s, m.mesh.l);
  assemble(m.mesh, m.elements, m.M, m.K);
  solve_modes(m, nmodes, m.mesh.ndof() <= 400);
  return m.omega2.head(nmodes).cwiseSqrt() / (2 * M_PI);
}

}  // namespace beam
