// btfz.compress, btfz.train and btfz.compare: the command line's pipelines (btfz_pipeline).
#include "module.hpp"

#include "btfz/btfz.h"

namespace py = pybind11;

namespace btfz::python {

void register_pipeline(py::module_& m) {
#ifndef BTFZ_PYTHON_PIPELINE
    // Built without btfz_pipeline: the names exist and say why they cannot run.
    for (const char* name : {"compress", "train", "compare"})
        m.def(name, [name](py::args, py::kwargs) {
            raise_error(std::string("btfz.") + name + ": this module was built without the btfz_pipeline library", py::none(),
                        BTFZ_ERROR_UNSUPPORTED, "", py::none());
        });
#endif
}

}  // namespace btfz::python
