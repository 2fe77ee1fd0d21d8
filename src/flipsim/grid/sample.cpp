// The sampling functions are defined inline in sample.h (hot in G2P and advection).
#include "flipsim/grid/sample.h"
