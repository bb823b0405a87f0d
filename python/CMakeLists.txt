# The `btfz` Python module (pybind11): build/python/btfz.*.so, imported with PYTHONPATH=build/python.
# The top level has found Python3 (Interpreter, Development) and pybind11 (BTFZ_PYTHON).
pybind11_add_module(btfz_python MODULE btfz_module.cpp pipeline.cpp)
set_target_properties(btfz_python PROPERTIES OUTPUT_NAME btfz
                      LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
target_link_libraries(btfz_python PRIVATE btfz_format)
# compress / train / compare need the pipeline library the command line runs (pipeline/).
if(TARGET btfz_pipeline)
  target_sources(btfz_python PRIVATE array_source.cpp)
  target_link_libraries(btfz_python PRIVATE btfz_pipeline)
  target_compile_definitions(btfz_python PRIVATE BTFZ_PYTHON_PIPELINE=1)
endif()

if(BTFZ_TESTS)
  # pytest on tests/python; exit 77 (skipped) when pytest or numpy cannot be imported.
  set(_env "PYTHONPATH=${PROJECT_BINARY_DIR}/python" "BTFZ_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
           "BTFZ_PYTEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/pytest-tmp")
  if(TARGET btfz)
    list(APPEND _env "BTFZ_TOOL=$<TARGET_FILE:btfz>")
  endif()
  if(TARGET btfz_format_shared)
    list(APPEND _env "BTFZ_C_LIBRARY=$<TARGET_FILE:btfz_format_shared>")
  endif()
  add_test(NAME "python: pytest tests/python"
           COMMAND ${CMAKE_COMMAND} -E env ${_env}
                   ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tests/python/run_pytest.py ${PROJECT_SOURCE_DIR}/tests/python)
  set_tests_properties("python: pytest tests/python" PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
  # The example at a small size (about 5 s): two budgets, the image strip (the plot needs matplotlib).
  if(TARGET btfz_pipeline)
    add_test(NAME "python: examples/python/psnr_vs_budget.py"
             COMMAND ${CMAKE_COMMAND} -E env ${_env}
                     ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tests/python/run_pytest.py --script
                     ${PROJECT_SOURCE_DIR}/examples/python/psnr_vs_budget.py --size 32 --budgets 8,16 --check
                     --out-dir ${CMAKE_CURRENT_BINARY_DIR}/psnr_vs_budget)
    set_tests_properties("python: examples/python/psnr_vs_budget.py" PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600
                         PASS_REGULAR_EXPRESSION "original_vs_decoded.png: light")
  endif()
endif()
