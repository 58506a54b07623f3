#include "config.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <toml++/toml.h>

#include "paths.hpp"

namespace beam {
namespace {

std::string node_text(const toml::node &n) {
  std::ostringstream os;
  if (n.is_string())
    os << '"' << n.value_or<std::string>("") << '"';
  else if (n.is_table())
    os << "(table)";
  else if (n.is_array())
    os << toml::toml_formatter(*n.as_array(), toml::format_flags::none);
  else
    os << toml::toml_formatter(n, toml::format_flags::none);
  return os.str();
}

class Reader {
 public:
  Reader(const toml::table &root, std::string file) : root_(root), file_(std::move(file)) {}

  [[noreturn]] void fail(const std::string &key, const std::string &value,
                         const std::string &why) const {
    std::string msg = file_ + ": " + key;
    if (!value.empty()) msg += " = " + value;
    msg += ": " + why;
    throw ConfigError(msg);
  }
  [[noreturn]] void fail_node(const std::string &key, const toml::node &n,
                              const std::string &why) const {
    std::string where;
    if (n.source().begin.line > 0) where = " (line " + std::to_string(n.source().begin.line) + ")";
    fail(key, node_text(n) + where, why);
  }

  const toml::node &need(const std::string &key) {
    const toml::node *n = root_.at_path(key).node();
    if (!n) fail(key, "", "missing (every key is required; see the default configuration)");
    used_.insert(key);
    return *n;
  }
  bool has(const std::string &key) const { return root_.at_path(key).node() != nullptr; }

  double num(const std::string &key) {
    const toml::node &n = need(key);
    double v;
    if (n.is_floating_point())
      v = n.as_floating_point()->get();
    else if (n.is_integer())
      v = static_cast<double>(n.as_integer()->get());
    else
      fail_node(key, n, "must be a number");
    if (std::isnan(v)) fail_node(key, n, "must not be nan");
    return v;
  }
  double positive(const std::string &key, const std::string &unit_hint = "") {
    double v = num(key);
    if (!(v > 0) || std::isinf(v))
      fail_node(key, need(key), "must be finite and > 0" + unit_hint);
    return v;
  }
  double nonneg(const std::string &key) {
    double v = num(key);
    if (!(v >= 0) || std::isinf(v)) fail_node(key, need(key), "must be finite and >= 0");
    return v;
  }
  double finite(const std::string &key) {
    double v = num(key);
    if (std::isinf(v)) fail_node(key, need(key), "must be finite");
    return v;
  }
  long integer(const std::string &key, long lo, long hi) {
    const toml::node &n = need(key);
    if (!n.is_integer()) fail_node(key, n, "must be an integer");
    long v = static_cast<long>(n.as_integer()->get());
    if (v < lo || v > hi)
      fail_node(key, n, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return v;
  }
  bool boolean(const std::string &key) {
    const toml::node &n = need(key);
    if (!n.is_boolean()) fail_node(key, n, "must be true or false");
    return n.as_boolean()->get();
  }
  std::string str(const std::string &key) {
    const toml::node &n = need(key);
    if (!n.is_string()) fail_node(key, n, "must be a string");
    return n.as_string()->get();
  }
  std::string choice(const std::string &key, const std::vector<std::string> &allowed) {
    std::string v = str(key);
    for (const auto &a : allowed)
      if (v == a) return v;
    std::string list;
    for (const auto &a : allowed) list += (list.empty() ? "" : ", ") + ("\"" + a + "\"");
    fail_node(key, need(key), "must be one of " + list);
  }

  // Every leaf and table in the file must have been read.
  void check_unknown() const { walk(root_, ""); }

 private:
  void walk(const toml::node &n, const std::string &path) const {
    if (auto *t = n.as_table()) {
      for (const auto &[k, v] : *t) {
        std::string p = path.empty() ? std::string(k.str()) : path + "." + std::string(k.str());
        if (!v.is_table() && !(v.is_array() && v.as_array()->is_array_of_tables()) &&
            !used_.count(p))
          fail_node(p, v, "unknown key");
        walk(v, p);
      }
    } else if (auto *a = n.as_array()) {
      if (!a->is_array_of_tables()) return;
      for (size_t i = 0; i < a->size(); ++i) walk(*a->get(i), path + "[" + std::to_string(i) + "]");
    }
  }

  const toml::table &root_;
  std::string file_;
  std::set<std::string> used_;
};

void merge(toml::table &dst, const toml::table &src) {
  for (const auto &[k, v] : src) {
    if (v.is_table() && dst.contains(k) && dst[k].is_table())
      merge(*dst[k].as_table(), *v.as_table());
    else
      dst.insert_or_assign(k, v);
  }
}

void apply_override(toml::table &root, const std::string &file, const std::string &ov) {
  const auto eq = ov.find('=');
  if (eq == std::string::npos || eq == 0)
    throw ConfigError(file + ": --set " + ov + ": expected key=value");
  const std::string key = ov.substr(0, eq), value = ov.substr(eq + 1);
  toml::table t;
  try {
    t = toml::parse(std::string_view(key + " = " + value), std::string_view("--set"));
  } catch (const toml::parse_error &) {
    try {
      if (value.find('\'') != std::string::npos) throw;  // not representable as a literal string
      t = toml::parse(std::string_view(key + " = '" + value + "'"), std::string_view("--set"));  // a bare word is a string
    } catch (const toml::parse_error &e) {
      throw ConfigError(file + ": --set " + ov + ": " + std::string(e.description()));
    }
  }
  if (!root.at_path(key).node())
    throw ConfigError(file + ": --set " + key + " = " + value + ": unknown key");
  merge(root, t);
}

std::vector<Patch> read_patches(Reader &r, const toml::table &root, const std::string &key,
                                const Config &c) {
  std::vector<Patch> out;
  const toml::node *n = root.at_path(key).node();
  if (!n) r.fail(key, "", "missing (list of [[" + key + "]] tables)");
  const toml::array *a = n->as_array();
  if (!a || !a->is_array_of_tables()) r.fail_node(key, *n, "must be an array of tables");
  const double l = c.element_length();
  for (size_t i = 0; i < a->size(); ++i) {
    const std::string p = key + "[" + std::to_string(i) + "]";
    Patch pt;
    pt.name = r.str(p + ".name");
    if (pt.name.empty() || pt.name.size() > 32) r.fail_node(p + ".name", r.need(p + ".name"), "must have 1 to 32 characters");
    pt.from_m = r.nonneg(p + ".from_m");
    pt.to_m = r.positive(p + ".to_m");
    if (pt.to_m > c.length * (1 + 1e-12))
      r.fail_node(p + ".to_m", r.need(p + ".to_m"),
                  "patch ends outside the beam (length " + std::to_string(c.length) + " m)");
    if (!(pt.to_m > pt.from_m))
      r.fail_node(p + ".to_m", r.need(p + ".to_m"), "must be greater than from_m");
    const double f = pt.from_m / l, t = pt.to_m / l;
    if (std::fabs(f - std::round(f)) > 1e-6)
      r.fail_node(p + ".from_m", r.need(p + ".from_m"),
                  "not on an element boundary (element length " + std::to_string(l) + " m)");
    if (std::fabs(t - std::round(t)) > 1e-6)
      r.fail_node(p + ".to_m", r.need(p + ".to_m"),
                  "not on an element boundary (element length " + std::to_string(l) + " m)");
    pt.first = static_cast<int>(std::lround(f));
    pt.last = static_cast<int>(std::lround(t)) - 1;
    if (pt.last < pt.first) /* from_m and to_m round to the same boundary */
      r.fail_node(p + ".to_m", r.need(p + ".to_m"),
                  "patch covers no element (element length " + std::to_string(l) + " m)");
    for (const auto &q : out)
      if (q.name == pt.name) r.fail_node(p + ".name", r.need(p + ".name"), "duplicate name");
    out.push_back(pt);
  }
  if (out.empty()) r.fail(key, "[]", "needs at least one patch");
  return out;
}

Material read_material(Reader &r, const std::string &key, bool piezo) {
  Material m;
  m.name = key.substr(key.rfind('.') + 1);
  m.Q11 = r.positive(key + ".Q11_pa");
  m.G13 = r.positive(key + ".G13_pa");
  m.rho = r.positive(key + ".rho_kg_m3");
  if (piezo) m.d15 = r.finite(key + ".d15_m_per_v");
  return m;
}

}  // namespace

Config load_config(const std::string &path, const std::vector<std::string> &overrides) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path + ": cannot open configuration file");
  std::stringstream ss;
  ss << in.rdbuf();
  return load_config_text(ss.str(), path, overrides);
}

Config load_config_text(std::string_view text, const std::string &path, const std::vector<std::string> &overrides) {
  Config c;
  c.file = path;
  toml::table root;
  try {
    root = toml::parse(text, std::string_view(path));
  } catch (const toml::parse_error &e) {
    throw ConfigError(path + ": line " + std::to_string(e.source().begin.line) + ": " +
                      std::string(e.description()));
  }
  for (const auto &ov : overrides) apply_override(root, path, ov);
  {
    std::ostringstream os;
    os << toml::toml_formatter(root);
    c.canonical = os.str();
  }

  Reader r(root, path);
  c.length = r.positive("beam.length_m");
  c.width = r.positive("beam.width_m");
  c.elements = static_cast<int>(r.integer("beam.elements", 1, 100000));
  c.t_face = r.positive("beam.face_thickness_m");
  c.t_core = r.positive("beam.core_thickness_m");
  c.kappa = r.positive("beam.shear_correction");
  if (c.kappa > 1) r.fail_node("beam.shear_correction", r.need("beam.shear_correction"), "must be in (0, 1]");
  c.face = read_material(r, "materials.face", false);
  c.piezo = read_material(r, "materials.piezo", true);
  c.foam = read_material(r, "materials.foam", false);
  c.act_form = r.choice("piezo.actuator_form", {"shear-resultant", "paper-eq85"}) == "paper-eq85"
                   ? ActuatorForm::PaperEq85
                   : ActuatorForm::ShearResultant;
  c.signal_gain = r.positive("piezo.signal_gain");
  c.actuators = read_patches(r, root, "actuators", c);
  c.sensors = read_patches(r, root, "sensors", c);
  {
    std::vector<std::pair<const Patch *, std::string>> all;
    for (size_t i = 0; i < c.actuators.size(); ++i) all.push_back({&c.actuators[i], "actuators[" + std::to_string(i) + "]"});
    for (size_t i = 0; i < c.sensors.size(); ++i) all.push_back({&c.sensors[i], "sensors[" + std::to_string(i) + "]"});
    for (size_t i = 0; i < all.size(); ++i)
      for (size_t j = 0; j < i; ++j) {
        const Patch &a = *all[i].first, &b = *all[j].first;
        if (a.first <= b.last && b.first <= a.last)
          r.fail_node(all[i].second + ".from_m", r.need(all[i].second + ".from_m"),
                      "patch '" + a.name + "' overlaps patch '" + b.name + "'");
        if (a.name == b.name)
          r.fail_node(all[i].second + ".name", r.need(all[i].second + ".name"),
                      "name also used by another patch");
      }
  }
  c.alpha = r.nonneg("damping.rayleigh_alpha");
  c.beta = r.nonneg("damping.rayleigh_beta");

  c.modes = static_cast<int>(r.integer("model.modes", 1, 200));
  if (c.modes > 2 * c.elements)
    r.fail_node("model.modes", r.need("model.modes"),
                "more than the " + std::to_string(2 * c.elements) + " DOF of the mesh");
  c.eigensolver = r.choice("model.eigensolver", {"auto", "dense", "sparse"});
  c.dense_max_dof = static_cast<int>(r.integer("model.dense_max_dof", 2, 20000));
  c.full_matrices_max_dof = static_cast<int>(r.integer("model.full_matrices_max_dof", 0, 20000));

  c.tau = r.positive("sampling.tau_s");
  // the bounds of the loaders (controller/law/mrof_gains.h, plant/sim/plant_model.h): a table beamctl and
  // beamsim would refuse is not written
  if (c.tau < 1e-6 || c.tau > 1.0)
    r.fail_node("sampling.tau_s", r.need("sampling.tau_s"), "must be in [1e-6, 1] s");
  c.N = static_cast<int>(r.integer("sampling.samples_per_period", 1, 1000));
  if (c.tau / c.N < 1e-7)
    r.fail_node("sampling.samples_per_period", r.need("sampling.samples_per_period"),
                "gives Delta = tau/N below 1e-7 s (100 ns)");
  c.pathological_margin = r.nonneg("sampling.pathological_margin");
  c.rank_tol = r.positive("sampling.rank_tolerance");
  if (c.rank_tol >= 1) r.fail_node("sampling.rank_tolerance", r.need("sampling.rank_tolerance"), "must be < 1");

  c.siso = r.choice("control.structure", {"mimo", "siso"}) == "siso";
  auto find_patch = [&](const std::string &key, const std::vector<Patch> &v) {
    std::string name = r.str(key);
    for (size_t i = 0; i < v.size(); ++i)
      if (v[i].name == name) return static_cast<int>(i);
    r.fail_node(key, r.need(key), "names no patch of that kind");
  };
  c.siso_actuator = find_patch("control.siso_actuator", c.actuators);
  c.siso_sensor = find_patch("control.siso_sensor", c.sensors);
  c.voltage_limit = r.num("control.voltage_limit_v");
  if (!(c.voltage_limit > 0))
    r.fail_node("control.voltage_limit_v", r.need("control.voltage_limit_v"), "must be > 0 (inf: no limit)");
  c.n_star = static_cast<int>(r.integer("control.n_star", 1, 1000000));
  c.rearm = r.boolean("control.rearm");
  c.latch = static_cast<int>(r.integer("control.latch_periods", 0, 1));

  c.surface_method = r.choice("surface.method", {"poles", "lqr"});
  c.damping_ratio = r.positive("surface.damping_ratio");
  c.frequency_scale = r.positive("surface.frequency_scale");
  c.lqr_q = r.positive("surface.lqr_q");
  c.lqr_r = r.positive("surface.lqr_r");
  {
    const toml::node &pn = r.need("surface.poles");
    const toml::array *pa = pn.as_array();
    if (!pa) r.fail_node("surface.poles", pn, "must be an array of [re, im] pairs");
    for (size_t i = 0; i < pa->size(); ++i) {
      const toml::array *pair = pa->get(i)->as_array();
      if (!pair || pair->size() != 2 || !pair->get(0)->is_number() || !pair->get(1)->is_number())
        r.fail_node("surface.poles", pn, "entry " + std::to_string(i) + " is not a [re, im] pair");
      std::complex<double> z(pair->get(0)->value_or(0.0), pair->get(1)->value_or(0.0));
      if (!(std::abs(z) < 1))
        r.fail_node("surface.poles", pn, "entry " + std::to_string(i) + " is not inside the unit circle");
      c.poles.push_back(z);
    }
  }

  c.r_min = r.finite("disturbance.r_min_n");
  c.r_max = r.finite("disturbance.r_max_n");
  if (!(c.r_max >= c.r_min))
    r.fail_node("disturbance.r_max_n", r.need("disturbance.r_max_n"), "must be >= r_min_n");
  if (c.r_max == c.r_min && c.r_max == 0)
    r.fail_node("disturbance.r_max_n", r.need("disturbance.r_max_n"), "the bound interval is empty");
  c.rate_sample = r.choice("disturbance.rate", {"period", "sample"}) == "sample";

  c.verify_max_radius = r.positive("verify.max_radius");
  auto scales = [&](const std::string &key) {
    const toml::node &n = r.need(key);
    const toml::array *a = n.as_array();
    if (!a) r.fail_node(key, n, "must be an array of numbers");
    std::vector<double> v;
    for (size_t i = 0; i < a->size(); ++i) {
      const toml::node *e = a->get(i);
      if (!e->is_number() || !(e->value_or(0.0) > 0) || std::isinf(e->value_or(0.0)))
        r.fail_node(key, n, "entry " + std::to_string(i) + " is not a finite number > 0");
      v.push_back(e->value_or(0.0));
    }
    return v;
  };
  c.lqr_mode_weights = scales("surface.lqr_mode_weights");
  if (!c.lqr_mode_weights.empty() && static_cast<int>(c.lqr_mode_weights.size()) != c.modes)
    r.fail_node("surface.lqr_mode_weights", r.need("surface.lqr_mode_weights"),
                "gives " + std::to_string(c.lqr_mode_weights.size()) + " weights for model.modes = " +
                    std::to_string(c.modes) + " retained modes (one per mode, or [] for all 1)");
  c.verify_stiffness = scales("verify.stiffness_scales");
  c.verify_beta = scales("verify.beta_scales");
  c.verify_mesh_factor = static_cast<int>(r.integer("verify.mesh_factor", 1, 64));
  {
    const std::string key = "verify.command_delay_s";
    const toml::node &n = r.need(key);
    const toml::array *a = n.as_array();
    if (!a || a->size() != 2 || !a->get(0)->is_number() || !a->get(1)->is_number())
      r.fail_node(key, n, "must be [min, max] in seconds");
    c.verify_delay_min = a->get(0)->value_or(0.0);
    c.verify_delay_max = a->get(1)->value_or(0.0);
    if (!(c.verify_delay_min >= 0) || !(c.verify_delay_max >= c.verify_delay_min) || !(c.verify_delay_max < c.tau))
      r.fail_node(key, n, "needs 0 <= min <= max < sampling.tau_s (" + std::to_string(c.tau) +
                              " s); 0 is a command latched at the period boundary");
  }
  c.verify_delay_points = static_cast<int>(r.integer("verify.delay_points", 1, 1000));
  c.verify_max_modes = static_cast<int>(r.integer("verify.max_modes", 1, 20000));

  r.check_unknown();
  return c;
}

std::string default_config_path(const char *argv0) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) exe = fs::absolute(argv0, ec);
  const fs::path installed = exe.parent_path().parent_path() / kShareRelDir / "beam.toml";
  if (fs::exists(installed)) return installed.string();
  return std::string(kSourceDefaultConfig);
}

}  // namespace beam
