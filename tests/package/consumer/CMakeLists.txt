# A program outside btfz's tree that takes the installed package the way an engine would.
cmake_minimum_required(VERSION 3.20)
project(btfz_consumer LANGUAGES C CXX)

find_package(btfz 0.1 REQUIRED COMPONENTS format)
if(NOT TARGET btfz::format OR NOT DEFINED btfz_GLSL_DIR)
  message(FATAL_ERROR "btfzConfig.cmake did not define btfz::format and btfz_GLSL_DIR")
endif()

# Plain C99 against the static library: no extra flags (the C++ runtime comes with the target).
add_executable(consumer_c_static consumer.c)
target_link_libraries(consumer_c_static PRIVATE btfz::format)
set_target_properties(consumer_c_static PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)

# Plain C99 against the shared library.
add_executable(consumer_c_shared consumer.c)
target_link_libraries(consumer_c_shared PRIVATE btfz::format_shared)
set_target_properties(consumer_c_shared PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)

# C++ with the C++ API (static library).
add_executable(consumer_cpp consumer.cpp)
target_link_libraries(consumer_cpp PRIVATE btfz::format)

# The engine component, when the consumer asks for it.
if(CONSUMER_ENGINE)
  find_package(btfz REQUIRED COMPONENTS engine)
  add_executable(consumer_engine consumer_engine.cpp)
  target_link_libraries(consumer_engine PRIVATE btfz::engine)
endif()
