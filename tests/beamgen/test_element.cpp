// Element tests: symmetry, definiteness, rigid-body modes, exact static response, and the
// closed forms of SPEC.md section 2 and of Friedman & Kosmatka (1993) to 1e-12 relative.
#include "fe.hpp"
#include "testutil.hpp"

using namespace beam;

static Material steel{"steel", 211e9, 78.7e9, 8030, 0};
static Material pzt{"pzt", 68.4e9, 24.8e9, 7900, 1.34e-9};
static Material foam{"foam", 85.5e6, 9.99e6, 100, 0};

static Section sandwich(const Material &core) {
  return laminate({{&steel, 0.01}, {&core, 0.001}, {&steel, 0.01}}, 0.02, 5.0 / 6.0);
}

// Theta sign flip between the F&K convention (theta = +w') and ours (theta = -w').
static const Eigen::Matrix4d kFlip = Eigen::Vector4d(1, -1, 1, -1).asDiagonal();

static void test_laminate_closed_form(void **) {
  // Symmetric three-layer stack: faces t_f, core t_c, h = 2 t_f + t_c, width b.
  const double b = 0.02, tf = 0.01, tc = 0.001, h = 2 * tf + tc, k = 5.0 / 6.0;
  for (const Material *core : {&pzt, &foam}) {
    const Section s = sandwich(*core);
    const double D = b / 12 * (steel.Q11 * (h * h * h - tc * tc * tc) + core->Q11 * tc * tc * tc);
    const double A11 = b * (2 * tf * steel.Q11 + tc * core->Q11);
    const double A55 = k * b * (2 * tf * steel.G13 + tc * core->G13);
    const double I1 = b * (2 * tf * steel.rho + tc * core->rho);
    const double I3 = b / 12 * (steel.rho * (h * h * h - tc * tc * tc) + core->rho * tc * tc * tc);
    ASSERT_LE(std::fabs(s.D11 - D) / D, 1e-12, "D11");
    ASSERT_LE(std::fabs(s.A11 - A11) / A11, 1e-12, "A11");
    ASSERT_LE(std::fabs(s.A55 - A55) / A55, 1e-12, "A55");
    ASSERT_LE(std::fabs(s.I1 - I1) / I1, 1e-12, "I1");
    ASSERT_LE(std::fabs(s.I3 - I3) / I3, 1e-12, "I3");
    ASSERT_LE(std::fabs(s.B11) / (s.A11 * h), 1e-14, "B11 = 0 for a symmetric stack");
    ASSERT_LE(std::fabs(s.I2) / (s.I1 * h), 1e-14, "I2 = 0 for a symmetric stack");
  }
}

static void test_symmetry_definiteness_rigid(void **) {
  for (double l : {0.04, 0.004, 0.0004}) {
    const Element e(sandwich(pzt), l);
    const Eigen::Matrix4d M = e.mass(), K = e.stiffness();
    ASSERT_LE(rel_err(M, M.transpose()), 1e-15, "M symmetric");
    ASSERT_LE(rel_err(K, K.transpose()), 1e-15, "K symmetric");
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> em(M), ek(K);
    assert_true(em.eigenvalues()(0) > 0);  // M positive definite
    // K: exactly two rigid-body modes of the free element, two positive eigenvalues
    const double kmax = ek.eigenvalues()(3);
    ASSERT_LE(std::fabs(ek.eigenvalues()(0)) / kmax, 1e-12, "K rigid eig 1");
    ASSERT_LE(std::fabs(ek.eigenvalues()(1)) / kmax, 1e-12, "K rigid eig 2");
    assert_true(ek.eigenvalues()(2) > 1e-6 * kmax);
    // translation w = 1 and rotation w = -x, theta = 1 (theta ~ -w') carry no strain
    const Eigen::Vector4d trans(1, 0, 1, 0), rot(0, 1, -l, 1);
    ASSERT_LE((K * trans).norm() / (kmax * trans.norm()), 1e-12, "K * translation");
    ASSERT_LE((K * rot).norm() / (kmax * rot.norm()), 1e-12, "K * rotation");
    ASSERT_LE(std::fabs(e.Bgamma.dot(trans)) + std::fabs(e.Bgamma.dot(rot)), 1e-12, "no shear in rigid motion");
    // rigid translation: kinetic energy = I1 l (total mass)
    ASSERT_LE(std::fabs(trans.dot(M * trans) - e.sec.I1 * l) / (e.sec.I1 * l), 1e-13, "total mass");
  }
}

static void test_friedman_kosmatka_closed_form(void **) {
  for (const Material *core : {&pzt, &foam})
    for (double l : {0.04, 0.01, 0.001}) {
      const Element e(sandwich(*core), l);
      const double EI = e.sec.D11, ph = 12 * EI / (e.sec.A55 * l * l);
      ASSERT_LE(std::fabs(e.phi - ph) / ph, 1e-15, "phi");
      // Stiffness, F&K convention, DOF [w1 th1 w2 th2].
      Eigen::Matrix4d Kfk;
      Kfk << 12, 6 * l, -12, 6 * l,
             6 * l, (4 + ph) * l * l, -6 * l, (2 - ph) * l * l,
             -12, -6 * l, 12, -6 * l,
             6 * l, (2 - ph) * l * l, -6 * l, (4 + ph) * l * l;
      Kfk *= EI / ((1 + ph) * l * l * l);
      // Consistent mass: translational (rho A) and rotary (rho I) parts.
      const double p2 = ph * ph;
      const double m11 = 13.0 / 35 + 7 * ph / 10 + p2 / 3, m12 = (11.0 / 210 + 11 * ph / 120 + p2 / 24) * l,
                   m13 = 9.0 / 70 + 3 * ph / 10 + p2 / 6, m14 = -(13.0 / 420 + 3 * ph / 40 + p2 / 24) * l,
                   m22 = (1.0 / 105 + ph / 60 + p2 / 120) * l * l, m24 = -(1.0 / 140 + ph / 60 + p2 / 120) * l * l;
      Eigen::Matrix4d Mt;
      Mt << m11, m12, m13, m14,
            m12, m22, -m14, m24,
            m13, -m14, m11, -m12,
            m14, m24, -m12, m22;
      Mt *= e.sec.I1 * l / ((1 + ph) * (1 + ph));
      const double r12 = (0.1 - ph / 2) * l, r22 = (2.0 / 15 + ph / 6 + p2 / 3) * l * l,
                   r24 = (-1.0 / 30 - ph / 6 + p2 / 6) * l * l;
      Eigen::Matrix4d Mr;
      Mr << 1.2, r12, -1.2, r12,
            r12, r22, -r12, r24,
            -1.2, -r12, 1.2, -r12,
            r12, r24, -r12, r22;
      Mr *= e.sec.I3 / ((1 + ph) * (1 + ph) * l);
      ASSERT_LE(rel_err(e.stiffness(), kFlip * Kfk * kFlip), 1e-12, "K vs Friedman-Kosmatka");
      ASSERT_LE(rel_err(e.mass(), kFlip * (Mt + Mr) * kFlip), 1e-12, "M vs Friedman-Kosmatka");

      // SPEC.md section 2: gamma = phi/(2 l (1+phi)) [-2, l, 2, l] . d
      const Eigen::RowVector4d g = ph / (2 * l * (1 + ph)) * Eigen::RowVector4d(-2, l, 2, l);
      ASSERT_LE(rel_err(e.Bgamma, g), 1e-12, "shear strain row");
      // gamma is constant along the element: theta + w' at interior points
      for (double xi : {0.1, 0.5, 0.9}) {
        const Eigen::RowVector4d dw = (e.cw.row(1) + 2 * xi * e.cw.row(2) + 3 * xi * xi * e.cw.row(3)) / l;
        ASSERT_LE(rel_err(e.Nt(xi) + dw, g), 1e-12, "gamma constant");
      }
      // sensor: b_e^T = G_sc e15 b phi/(2(1+phi)) [-2, l, 2, l]
      const double Gsc = 100, b = 0.02, e15 = pzt.G13 * pzt.d15;
      ASSERT_LE(rel_err(sensor_row(e, b, pzt, Gsc),
                        Gsc * e15 * b * ph / (2 * (1 + ph)) * Eigen::RowVector4d(-2, l, 2, l)), 1e-12, "sensor row");
      // actuator, shear-resultant: kappa b G13 d15 phi/(2(1+phi)) [-2, l, 2, l]^T
      const double kap = 5.0 / 6.0;
      ASSERT_LE(rel_err(actuator_load(e, ActuatorForm::ShearResultant, kap, b, pzt, 0.001, 0.01),
                        kap * b * pzt.G13 * pzt.d15 * ph / (2 * (1 + ph)) * Eigen::Vector4d(-2, l, 2, l)),
                1e-12, "actuator shear-resultant");
      // actuator, paper eq. 85: G13 d15 h int(N_theta), int(N_theta) = [1, l phi/2, -1, l phi/2]/(1+phi)
      const double hbar = 0.5 * (0.001 + 0.01);
      ASSERT_LE(rel_err(actuator_load(e, ActuatorForm::PaperEq85, kap, b, pzt, 0.001, 0.01),
                        pzt.G13 * pzt.d15 * hbar / (1 + ph) * Eigen::Vector4d(1, l * ph / 2, -1, l * ph / 2)),
                1e-12, "actuator paper-eq85");
    }
}

static void test_static_tip_load_exact(void **) {
  // Interdependent interpolation is exact for the static Timoshenko cantilever:
  // tip deflection P L^3 / (3 EI) + P L / (kappa G A), for any element count.
  const Section s = sandwich(pzt);
  const double L = 0.4, P = 10;
  for (int ne : {1, 3, 10}) {
    Mesh mesh;
    mesh.ne = ne;
    mesh.l = L / ne;
    mesh.section_of.assign(ne, 0);
    Eigen::SparseMatrix<double> M, K;
    assemble(mesh, {Element(s, mesh.l)}, M, K);
    Eigen::VectorXd f = Eigen::VectorXd::Zero(mesh.ndof());
    f(mesh.tip_w()) = P;
    const Eigen::VectorXd d = Eigen::MatrixXd(K).ldlt().solve(f);
    const double exact = P * L * L * L / (3 * s.D11) + P * L / s.A55;
    ASSERT_LE(std::fabs(d(mesh.tip_w()) - exact) / exact, 1e-12, "static tip deflection");
    const double th_exact = -P * L * L / (2 * s.D11);  // theta = -w' for the bending part
    ASSERT_LE(std::fabs(d(mesh.tip_w() + 1) - th_exact) / std::fabs(th_exact), 1e-12, "static tip rotation");
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_laminate_closed_form),
      cmocka_unit_test(test_symmetry_definiteness_rigid),
      cmocka_unit_test(test_friedman_kosmatka_closed_form),
      cmocka_unit_test(test_static_tip_load_exact),
  };
  return cmocka_run_group_tests(tests, nullptr, nullptr);
}
