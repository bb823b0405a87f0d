// Shared between the files of the btfz Python module.
#pragma once

#include <pybind11/pybind11.h>

#include <string>

namespace btfz::python {

// Raises btfz.Error (a RuntimeError) with its attributes: issue (spec section 10 id or None),
// code (a BTFZ_ERROR_* of btfz.h), chunk, offset (None when unknown) and message.
[[noreturn]] void raise_error(const std::string& message, pybind11::object issue, int code, const std::string& chunk,
                              pybind11::object offset);

// btfz.compress, btfz.train, btfz.compare (pipeline.cpp).
void register_pipeline(pybind11::module_& m);

}  // namespace btfz::python
