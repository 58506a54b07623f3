// Finite-element model of the sandwich beam (SPEC.md sections 1-2).
// Units: SI throughout (m, kg, s, N, Pa, V, C).
// Convention (the paper's): u = z*theta, shear strain gamma = theta + dw/dx, so theta ~ -dw/dx.
// Nodal DOF order per node: (w, theta). Element DOF vector: [w1, th1, w2, th2].
#pragma once

#include <Eigen/Dense>
#include <Eigen/SparseCore>
#include <string>
#include <vector>

namespace beam {

struct Material {
  std::string name;
  double Q11 = 0;   // reduced axial stiffness [Pa]
  double G13 = 0;   // transverse shear modulus [Pa]
  double rho = 0;   // density [kg/m^3]
  double d15 = 0;   // shear piezoelectric constant [m/V], 0 for passive materials
};

struct Layer {
  const Material *mat = nullptr;
  double t = 0;     // thickness [m]
};

// Equivalent single-layer section properties of one laminate (SPEC.md section 2).
struct Section {
  double A11 = 0;   // extensional stiffness [N]
  double B11 = 0;   // coupling stiffness [N m] (0 for a symmetric stack)
  double D11 = 0;   // bending stiffness [N m^2]
  double A55 = 0;   // shear stiffness, kappa included [N]
  double I1 = 0;    // mass per length [kg/m]
  double I2 = 0;    // first mass moment per length [kg] (0 for a symmetric stack)
  double I3 = 0;    // rotary inertia per length [kg m]
};

// Layers listed from bottom (z = -h/2) to top; width b [m]; shear correction kappa.
Section laminate(const std::vector<Layer> &layers, double b, double kappa);

// Element with interdependent interpolation (w cubic, theta quadratic), exact for the static
// homogeneous Timoshenko equations.
struct Element {
  double l = 0;                 // length [m]
  Section sec;
  double phi = 0;               // 12 D11 / (A55 l^2)
  Eigen::Matrix4d cw;           // w(xi)     = sum_i cw(i, j) xi^i  for unit DOF j, xi = x/l
  Eigen::Matrix<double, 3, 4> ct; // theta(xi) = sum_i ct(i, j) xi^i
  Eigen::RowVector4d Bgamma;    // constant shear strain per unit DOF [1/m, 1]

  Element(const Section &s, double length);
  Eigen::RowVector4d Nw(double xi) const;
  Eigen::RowVector4d Nt(double xi) const;
  Eigen::RowVector4d dNt_dx(double xi) const;
  Eigen::Matrix4d mass() const;       // int I1 Nw^T Nw + I3 Nt^T Nt dx (exact Gauss)
  Eigen::Matrix4d stiffness() const;  // int D11 Nt'^T Nt' + A55 Bg^T Bg dx (exact Gauss)
  Eigen::Vector4d int_Nt() const;     // int Nt^T dx
};

// Per-volt nodal load of a shear actuator on one element [N/V, N m/V].
enum class ActuatorForm { ShearResultant, PaperEq85 };
Eigen::Vector4d actuator_load(const Element &e, ActuatorForm form, double kappa, double b,
                              const Material &pzt, double t_core, double t_face);
// Sensor row: y = b^T d_dot [V per (m/s, rad/s)], y = G_sc dq/dt, q = e15 b int(gamma).
Eigen::RowVector4d sensor_row(const Element &e, double b, const Material &pzt, double G_sc);

// Cantilever mesh: element e (0-based) spans [e l, (e+1) l]; node 0 clamped and removed.
struct Mesh {
  int ne = 0;
  double l = 0;
  std::vector<int> section_of;          // section index per element
  int ndof() const { return 2 * ne; }
  // global DOF of element-local DOF j (0..3), or -1 for the clamped node
  int gdof(int e, int j) const { return 2 * e + j - 2; }
  int tip_w() const { return 2 * ne - 2; }
};

// Assembles global M and K (sparse, full symmetric storage) for the given sections.
void assemble(const Mesh &mesh, const std::vector<Element> &elem_of_section,
              Eigen::SparseMatrix<double> &M, Eigen::SparseMatrix<double> &K);

}  // namespace beam
