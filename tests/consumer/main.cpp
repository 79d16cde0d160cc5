// Uses the installed voxnorm: builds the example model, writes it and reads it back.
#include <voxnorm/formats.hpp>
#include <voxnorm/shapes.hpp>

int main() {
  const voxnorm::ExampleModel ex = voxnorm::make_example_model();
  const voxnorm::Model back = voxnorm::read_vxl(voxnorm::write_vxl(ex.model), "memory");
  return back.sections.size() == 2 ? 0 : 1;
}
