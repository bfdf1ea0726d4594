# kinbench's dependencies, in one list: CMakeLists.txt finds them with find_package(... REQUIRED)
# and the installed kinbenchConfig.cmake, which includes this same file, with find_dependency,
# so the build and every find_package(kinbench) cannot disagree (docs/adding-a-backend.md). A
# new backend's library is one line here (and its Debian package in scripts/install-deps).
#
# Each entry is the arguments of one find_package call. All of them are Debian packages.
set(KINBENCH_PACKAGES
  "Eigen3 3.3 NO_MODULE"   # libeigen3-dev
  "Ceres"                  # libceres-dev
  "NLopt"                  # libnlopt-cxx-dev
  "GSL 2"                  # libgsl-dev (CMake's FindGSL: GSL::gsl)
  "nlohmann_json 3.10"     # nlohmann-json3-dev
  "tomlplusplus 3"         # libtomlplusplus-dev
  "CLI11"                  # libcli11-dev
)
# pkg-config modules, as "<prefix> <module>": the target is PkgConfig::<prefix>.
set(KINBENCH_PKG_CONFIG_MODULES
  "IPOPT ipopt"            # coinor-libipopt-dev
)

# Finds every dependency: `how` is find_package (the build: each REQUIRED) or find_dependency
# (the package config: a missing one makes find_package(kinbench) fail, saying which). A
# macro, so that what each find sets (GSL_VERSION, NLopt's targets, ...) is the caller's.
macro(kinbench_find_dependencies how)
  foreach(_kinbench_dep IN LISTS KINBENCH_PACKAGES)
    separate_arguments(_kinbench_args UNIX_COMMAND "${_kinbench_dep}")
    if("${how}" STREQUAL "find_dependency")
      find_dependency(${_kinbench_args})
    else()
      find_package(${_kinbench_args} REQUIRED)
    endif()
  endforeach()
  if(KINBENCH_PKG_CONFIG_MODULES)
    if("${how}" STREQUAL "find_dependency")
      find_dependency(PkgConfig)
    else()
      find_package(PkgConfig REQUIRED)
    endif()
    foreach(_kinbench_mod IN LISTS KINBENCH_PKG_CONFIG_MODULES)
      separate_arguments(_kinbench_args UNIX_COMMAND "${_kinbench_mod}")
      list(GET _kinbench_args 0 _kinbench_prefix)
      list(GET _kinbench_args 1 _kinbench_module)
      if(NOT TARGET PkgConfig::${_kinbench_prefix})
        pkg_check_modules(${_kinbench_prefix} REQUIRED IMPORTED_TARGET ${_kinbench_module})
      endif()
    endforeach()
  endif()
  # A macro runs in its caller's scope (a package config: the consumer's): leave nothing.
  unset(_kinbench_dep)
  unset(_kinbench_mod)
  unset(_kinbench_args)
  unset(_kinbench_prefix)
  unset(_kinbench_module)
endmacro()
