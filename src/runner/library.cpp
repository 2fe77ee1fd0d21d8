// The installed shared library (libflipsim.so, src/runner/CMakeLists.txt) is the core, io,
// surface, render and runner archives taken whole; CMake wants a source of its own for it.
