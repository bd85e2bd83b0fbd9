// Writes every calibration-set preset to <dir>/<name>.json (acquire/sim/configs/calib_*.json;
// sim.calibration_views_test checks that they equal the presets).
#include <iostream>

#include "acquire/sim/calibration_views.h"
#include "core/error.h"
#include "core/file_util.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: tracemet_sim_write_calib_configs <dir>\n";
    return 2;
  }
  try {
    for (const std::string& name : tracemet::sim::calibration_preset_names()) {
      const std::string path = std::string(argv[1]) + "/" + name + ".json";
      tracemet::write_file_atomic(path, tracemet::dump_json(tracemet::sim::to_json(
                                            tracemet::sim::preset_calibration_set_config(name))));
      std::cout << path << "\n";
    }
  } catch (const tracemet::Error& e) {
    std::cerr << "error: " << e.what() << "\n";
    return static_cast<int>(e.exit_code());
  }
  return 0;
}
