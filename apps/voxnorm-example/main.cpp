// voxnorm-example OUTPUT.vxl: writes the bundled demo model (and OUTPUT.hva) for the README demo.
#include <iostream>

#include "voxnorm/files.hpp"
#include "voxnorm/formats.hpp"
#include "voxnorm/shapes.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: voxnorm-example OUTPUT.vxl   (writes a demo model and its .hva; overwrites)\n";
    return 1;
  }
  try {
    const voxnorm::ExampleModel example = voxnorm::make_example_model();
    voxnorm::AtomicWriteBatch batch;
    batch.stage(argv[1], voxnorm::write_vxl(example.model), true);
    batch.stage(voxnorm::hva_path_for(argv[1]), voxnorm::write_hva(example.animation), true);
    batch.commit();
  } catch (const voxnorm::Error& e) {
    std::cerr << "voxnorm-example: error: " << e.what() << "\n";
    return 3;
  }
  return 0;
}
