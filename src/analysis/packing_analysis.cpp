#include "crushdem/analysis/packing_analysis.hpp"
