// JSON text output for the info and validate reports: the one implementation in btfz/json_text.hpp.
#pragma once

#include "btfz/json_text.hpp"
