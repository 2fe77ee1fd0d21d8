# Fuzz targets for the readers of user files (the scene with --set, OBJ/PLY/STL meshes,
# particle frames, checkpoints, the surface meshes `flipsim render` reads and the whitewater files). Every build
# replays the committed seed corpus through each target as a test (label fast; under the
# sanitizer build, that is the corpus replayed under ASan + UBSan). With -DFLIPSIM_FUZZ=ON and
# clang, the same targets are also built as libFuzzer binaries fuzz_<target> (scripts/fuzz.sh
# runs them).
set(FLIPSIM_FUZZ_TARGETS scene mesh_obj mesh_ply mesh_stl particles checkpoint surface_ply surface_obj whitewater)
foreach(t ${FLIPSIM_FUZZ_TARGETS})
  # The mesh targets are one source, one reader each, and so are the surface targets.
  set(src fuzz_${t}.cpp)
  set(libs flipsim flipsim_io)
  if(t MATCHES "^mesh_(.*)$")
    set(src fuzz_mesh.cpp)
  elseif(t MATCHES "^surface_(.*)$")
    set(src fuzz_surface.cpp)
    set(libs flipsim_surface)
  elseif(t STREQUAL "whitewater")
    set(libs flipsim_whitewater)
  endif()
  set(exes replay_${t})
  add_executable(replay_${t} ${src} replay_main.cpp)
  # Every input must be read in under a second, under the sanitizers too (fuzz/replay_main.cpp).
  add_test(NAME fuzz.replay.${t} COMMAND replay_${t} --max-seconds 1 ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t})
  set_tests_properties(fuzz.replay.${t} PROPERTIES LABELS fast)
  if(FLIPSIM_FUZZ)
    list(APPEND exes fuzz_${t})
    add_executable(fuzz_${t} ${src})
    target_compile_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  endif()
  foreach(exe ${exes})
    if(t MATCHES "^(mesh|surface)_(.*)$")
      target_compile_definitions(${exe} PRIVATE FLIPSIM_FUZZ_EXT=".${CMAKE_MATCH_2}")
    endif()
    target_include_directories(${exe} PRIVATE ${PROJECT_SOURCE_DIR})
    target_link_libraries(${exe} PRIVATE ${libs} flipsim_warnings)
  endforeach()
endforeach()
