// The Python module: a scene loaded, stepped and steered from Python (the operator's inputs set
// before any step), its height grid and particles read as numpy arrays that are views into the
// simulation's own memory (no copies), the last step's metrics as a dict keyed as the metrics CSV,
// and the whole state saved to bytes and restored. See docs/python.md.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "src/Soilbox.h"

namespace py = pybind11;

namespace {

struct PySimulation {
  soilbox::SceneConfig scene;
  std::string replayName;
  std::unique_ptr<soilbox::Simulation> sim;
};

soilbox::SceneConfig sceneFrom(const std::optional<std::string>& path,
                               const std::optional<std::string>& fidelity) {
  soilbox::SceneConfig scene = path ? soilbox::loadScene(*path) : soilbox::defaultScene();
  if (fidelity) {
    const std::optional<soilbox::Preset> p = soilbox::presetNamed(*fidelity);
    if (!p)
      throw std::invalid_argument("fidelity '" + *fidelity + "'; expected grid, fast, balanced or accurate");
    soilbox::applyPreset(scene, *p, "fidelity");
  }
  return scene;
}

// A read-only array over memory the simulation owns; `owner` (the Python Simulation) stays alive
// as long as the array does. An empty array owns nothing (an empty vector's data() may be null).
py::array view(const double* data, std::vector<py::ssize_t> shape, std::vector<py::ssize_t> strides,
               py::handle owner) {
  if (data == nullptr || shape[0] == 0) return py::array(py::dtype::of<double>(), shape, strides);
  py::array a(py::dtype::of<double>(), std::move(shape), std::move(strides), data, owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

}  // namespace

PYBIND11_MODULE(soilbox, m) {
  m.doc() = "Soilbox: a tracked dozer on deformable soil, stepped and steered from Python";
  m.attr("__version__") = SOILBOX_VERSION;
  py::register_exception<soilbox::InputError>(m, "InputError", PyExc_ValueError);
  py::register_exception<soilbox::DivergenceError>(m, "DivergenceError", PyExc_RuntimeError);

  py::class_<PySimulation>(m, "Simulation")
      .def(py::init([](std::optional<std::string> scene, std::optional<std::string> replay,
                       std::optional<std::string> fidelity) {
             auto s = std::make_unique<PySimulation>();
             s->scene = sceneFrom(scene, fidelity);
             soilbox::Replay r;
             if (replay) {
               // "scene": the scene's own replay key, if it has one (the built-in scene's is the
               // compiled-in push).
               s->replayName = *replay == "scene" ? s->scene.replayPath : *replay;
               if (!s->replayName.empty()) r = soilbox::Replay::load(s->replayName);
             }
             s->sim = std::make_unique<soilbox::Simulation>(s->scene, std::move(r));
             return s;
           }),
           py::arg("scene") = py::none(), py::arg("replay") = py::none(), py::arg("fidelity") = py::none(),
           "Loads a scene file (None: the built-in default scene). replay: a .keys file, \"scene\" for the "
           "scene's own replay, or None for none (the inputs come from set_input alone). fidelity: a "
           "preset name, as --fidelity.")
      .def(
          "step",
          [](PySimulation& s, long n) {
            py::gil_scoped_release release;
            for (long k = 0; k < n; ++k) s.sim->step();
          },
          py::arg("n") = 1, "Advances n fixed steps (raises DivergenceError).")
      .def_property_readonly(
          "time", [](const PySimulation& s) { return s.sim->time(); }, "s, simulated")
      .def_property_readonly("steps", [](const PySimulation& s) { return s.sim->steps(); })
      .def_property_readonly(
          "step_size", [](const PySimulation& s) { return s.scene.sim.step; }, "s")
      .def_property_readonly(
          "duration", [](const PySimulation& s) { return s.scene.sim.duration; },
          "s, the scene's simulation.duration")
      .def(
          "set_input",
          [](PySimulation& s, std::optional<double> throttle, std::optional<double> steer,
             std::optional<double> blade, std::optional<double> hold) {
            soilbox::InputOverride in;
            in.throttle = throttle;
            in.steer = steer;
            in.bladeRate = blade;
            in.holdDepth = hold;
            s.sim->setInput(in);
          },
          py::arg("throttle") = py::none(), py::arg("steer") = py::none(), py::arg("blade") = py::none(),
          py::arg("hold") = py::none(),
          "The operator's inputs from the next step on, over the replay's: throttle, steer and blade "
          "(the lift valve, + raises) in [-1, 1], hold the depth hold's cut in m. An axis given None "
          "follows the replay; blade and hold are one axis (hold wins when both are given).")
      .def(
          "clear_input", [](PySimulation& s) { s.sim->clearInput(); }, "Hands every axis back to the replay.")
      .def(
          "heights",
          [](py::object self) {
            const soil::HeightGrid& g = self.cast<const PySimulation&>().sim->grid();
            const auto d = static_cast<py::ssize_t>(sizeof(double));
            return view(g.heights().data(), {g.ny(), g.nx()}, {g.nx() * d, d}, self);
          },
          "The surface height of every cell (m), shape (ny, nx), [j, i] the cell at x0 + (i + 0.5) dx, "
          "y0 + (j + 0.5) dx: a read-only view of the grid, which the next step changes.")
      .def_property_readonly(
          "grid",
          [](const PySimulation& s) {
            const soil::GridSpec& g = s.sim->grid().spec();
            py::dict d;
            d["nx"] = g.nx;
            d["ny"] = g.ny;
            d["dx"] = g.dx;
            d["x0"] = g.x0;
            d["y0"] = g.y0;
            return d;
          },
          "The grid's size, cell size (m) and lower corner (m).")
      .def(
          "particles",
          [](py::object self) {
            const soil::DemWorld* dem = self.cast<const PySimulation&>().sim->dem();
            const auto d = static_cast<py::ssize_t>(sizeof(double));
            const auto v = static_cast<py::ssize_t>(sizeof(Eigen::Vector3d));
            static const std::vector<Eigen::Vector3d> none3;
            static const std::vector<double> none1;
            const auto& p = dem ? dem->state().position : none3;
            const auto& u = dem ? dem->state().velocity : none3;
            const auto& r = dem ? dem->state().radius : none1;
            const auto n = static_cast<py::ssize_t>(p.size());
            py::dict out;
            out["position"] = view(n ? p[0].data() : nullptr, {n, 3}, {v, d}, self);
            out["velocity"] = view(n ? u[0].data() : nullptr, {n, 3}, {v, d}, self);
            out["radius"] = view(r.data(), {n}, {d}, self);
            return out;
          },
          "The DEM spheres: position and velocity (m, m/s; shape (n, 3)) and radius (m; (n,)), "
          "read-only views valid until the next step (which may add or remove spheres).")
      .def(
          "metrics",
          [](const PySimulation& s) {
            const std::vector<std::string> names = soilbox::metricNames(s.scene.tools);
            const std::vector<double> values = soilbox::metricValues(*s.sim);
            py::dict d;
            for (std::size_t k = 0; k < names.size() && k < values.size(); ++k)
              d[names[k].c_str()] = values[k];
            return d;
          },
          "The last step's metrics, keyed as the metrics CSV's columns (docs/outputs.md).")
      .def(
          "save",
          [](const PySimulation& s) {
            const std::vector<unsigned char> b = s.sim->save();
            return py::bytes(reinterpret_cast<const char*>(b.data()), b.size());
          },
          "The whole state as bytes (Simulation::save).")
      .def(
          "restore",
          [](PySimulation& s, const py::bytes& bytes) {
            const std::string b = bytes;
            try {
              s.sim->restore(std::vector<unsigned char>(b.begin(), b.end()));
            } catch (const std::runtime_error& e) {
              throw py::value_error(e.what());
            }
          },
          py::arg("state"),
          "Restores bytes from save() of a simulation of the same scene and replay; it goes on bit "
          "for bit as the one that saved them. Raises ValueError for bytes of another scene.")
      .def(
          "state_hash", [](const PySimulation& s) { return s.sim->stateHash(); },
          "64-bit FNV-1a digest of the state (the summary's state_hash)")
      .def_property_readonly(
          "dozer_settings",
          [](const PySimulation& s) {
            py::dict d;
            if (!s.scene.dozer) return d;
            const vehicle::DozerSettings& z = *s.scene.dozer;
            d["blade_forward_offset"] = z.bladeForwardOffset;
            d["blade_width"] = z.bladeWidth;
            d["blade_lift_speed"] = z.bladeLiftSpeed;
            d["hold_lookahead"] = z.holdLookahead;
            return d;
          },
          "A few of the dozer's settings a controller needs (m, m/s); empty without one.");
}
