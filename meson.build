project('pynet', 'c', 'fortran',
  version : '0.1.0',
  license : 'MIT',
  meson_version : '>= 1.4.0',
  default_options : ['buildtype=release', 'fortran_std=f2008', 'warning_level=2'],
)

py = import('python').find_installation(pure : false)
fc = meson.get_compiler('fortran')

# netcdf-fortran's .pc lists -I/usr/include, which pkg-config drops as a system
# path; gfortran does not search it for .mod files, so say it again.
netcdf_fortran = dependency('netcdf-fortran')
netcdf_moddir = netcdf_fortran.get_variable(pkgconfig : 'fmoddir', default_value : '')
# threads over elements and nodes in the right-hand side and the stage
# updates (OMP_NUM_THREADS; docs/performance.md)
openmp = dependency('openmp', language : 'fortran')

fortran_args = fc.get_supported_arguments('-fno-range-check', '-Wno-compare-reals', '-fno-trapping-math', '-ffp-contract=off')
if netcdf_moddir != ''
  fortran_args += '-I' + netcdf_moddir
endif
# The target CPU (meson.options): it decides which machines can run the build
# at all, so it applies to every build type. auto is x86-64-v3 on x86-64: as
# fast as native where measured, and it runs on every x86-64 CPU since 2013-15
# (README "Target CPU", docs/performance.md §1c).
cpu = get_option('cpu')
if cpu == 'auto'
  cpu = host_machine.cpu_family() == 'x86_64' ? 'x86-64-v3' : 'generic'
endif
message('target CPU: ' + cpu)
if cpu.startswith('x86-64-')
  if host_machine.cpu_family() != 'x86_64'
    error('-Dcpu=' + cpu + ' is an x86-64 level; this machine is ' + host_machine.cpu_family()
          + ': use -Dcpu=native or -Dcpu=generic')
  endif
  fortran_args += '-march=' + cpu
elif cpu == 'native'
  fortran_args += fc.get_supported_arguments('-march=native')
endif
if get_option('buildtype') == 'release'
  fortran_args += fc.get_supported_arguments('-funroll-loops')
  # 256-bit vectors where the target has wider or narrower ones to choose
  # from: -march=native takes 128 on znver1 and 512 on AVX-512 CPUs, v4 takes
  # 512; 256 made the element pass 6-7 % faster on znver1 (docs/performance.md
  # §1). v3 uses 256 already, v2 and generic have no 256-bit vectors.
  if cpu in ['native', 'x86-64-v4']
    fortran_args += fc.get_supported_arguments('-mprefer-vector-width=256')
  endif
endif

version_source = configure_file(
  input : 'fortran/core/pynet_version.f90.in',
  output : 'pynet_version.f90',
  configuration : {'VERSION' : meson.project_version()},
)
# the defaults of the &scene and &solver keys, from the case schema, for the
# core's own scene_type and controller_type (the core reads no case file)
case_defaults_source = custom_target('pynet_case_defaults.f90',
  input : ['fortran/io/generate_case_keys.py', 'pynet/schema.py'],
  output : 'pynet_case_defaults.f90',
  command : [py, '@INPUT0@', '@INPUT1@', '@OUTPUT@', '--defaults'],
)

# the core: physics and integrators, no I/O, no NetCDF (fortran/core)
core_sources = files(
  'fortran/core/pynet_kinds.f90',
  'fortran/core/pynet_threads.f90',
  'fortran/core/pynet_error.f90',
  'fortran/core/pynet_text.f90',
  'fortran/core/pynet_ode.f90',
  'fortran/core/pynet_integrator.f90',
  'fortran/core/pynet_adaptive.f90',
  'fortran/core/pynet_dopri5.f90',
  'fortran/core/pynet_dop853.f90',
  'fortran/core/pynet_rosenbrock.f90',
  'fortran/core/pynet_verlet.f90',
  'fortran/core/pynet_mesh.f90',
  'fortran/core/pynet_scene.f90',
  'fortran/core/pynet_energy.f90',
  'fortran/core/pynet_tether_law.f90',
  'fortran/core/pynet_orbit_field.f90',
  'fortran/core/pynet_tether_jacobian.f90',
  'fortran/core/pynet_element_runs.f90',
  'fortran/core/pynet_net_data.f90',
  'fortran/core/pynet_net_contact.f90',
  'fortran/core/pynet_net_stability.f90',
  'fortran/core/pynet_net_build.f90',
  'fortran/core/pynet_net_kernels.f90',
  'fortran/core/pynet_net_energies.f90',
  'fortran/core/pynet_net_events.f90',
  'fortran/core/pynet_net_model.f90',
  'fortran/core/pynet_simulation.f90',
  'fortran/core/pynet_budget.f90',
  'fortran/core/pynet_segments.f90',
  'fortran/core/pynet_contact_pairs.f90',
  'fortran/core/pynet_contact_law.f90',
  'fortran/core/pynet_contact_history.f90',
  'fortran/core/pynet_contact.f90',
  'fortran/core/pynet_crossings.f90',
)
# the case schema's keys as Fortran (types at their defaults, namelist reads,
# range checks, effective-namelist text), generated from the one table that
# the Python package and docs/namelist.md read too (pynet/schema.py)
case_keys_source = custom_target('pynet_case_keys.f90',
  input : ['fortran/io/generate_case_keys.py', 'pynet/schema.py'],
  output : 'pynet_case_keys.f90',
  command : [py, '@INPUT0@', '@INPUT1@', '@OUTPUT@'],
)
# reading cases and writing trajectories with netcdf-fortran (fortran/io)
io_sources = files(
  'fortran/io/pynet_mesh_file.f90',
  'fortran/io/pynet_namelist_text.f90',
  'fortran/io/pynet_case.f90',
  'fortran/io/pynet_output.f90',
  'fortran/io/pynet_session.f90',
)

pynet_core_lib = static_library('pynet_core',
  core_sources, version_source, case_defaults_source,
  fortran_args : fortran_args,
  dependencies : openmp,
  pic : true,
)
pynet_core_dep = declare_dependency(link_with : pynet_core_lib, dependencies : openmp)
pynet_io_lib = static_library('pynet_io',
  io_sources, case_keys_source,
  fortran_args : fortran_args,
  dependencies : [pynet_core_dep, netcdf_fortran],
  pic : true,
)
pynet_dep = declare_dependency(link_with : [pynet_io_lib, pynet_core_lib],
  dependencies : [netcdf_fortran, openmp])

executable('pynet-run', 'fortran/app/pynet_run.f90',
  fortran_args : fortran_args,
  override_options : ['fortran_std=f2018'],
  dependencies : pynet_dep,
  link_language : 'fortran',
  install : true,
)

# f2py bindings: the api module only, flat C-kind arguments
numpy_dep = dependency('numpy')
incdir_f2py = run_command(py,
  ['-c', 'import numpy.f2py; print(numpy.f2py.get_include())'], check : true).stdout().strip()
# a plain -I: include_directories() refuses an absolute path inside the source
# tree, which this is when the environment lives there (.venv, .ci/install)
f2py_c_args = ['-I' + incdir_f2py]
f2py_source = custom_target('_pynetmodule.c',
  input : 'fortran/api/pynet_api.f90',
  output : ['_pynetmodule.c', '_pynet-f2pywrappers2.f90'],
  command : [py, '-m', 'numpy.f2py', '@INPUT@', '-m', '_pynet', '--lower', '--build-dir', '@OUTDIR@'],
)
py.extension_module('_pynet',
  'fortran/api/pynet_api.f90', f2py_source, incdir_f2py / 'fortranobject.c',
  fortran_args : fortran_args,
  c_args : f2py_c_args,
  dependencies : [pynet_dep, numpy_dep, py.dependency()],
  link_language : 'fortran',
  subdir : 'pynet',
  install : true,
)

py.install_sources(
  'pynet/__init__.py',
  'pynet/__main__.py',
  'pynet/_core.py',
  'pynet/exceptions.py',
  'pynet/_validate.py',
  'pynet/mesh.py',
  'pynet/nets.py',
  'pynet/fidelity.py',
  'pynet/case.py',
  'pynet/schema.py',
  'pynet/launch.py',
  'pynet/dataset.py',
  'pynet/indexes.py',
  'pynet/plot.py',
  'pynet/cli.py',
  'pynet/sweep.py',
  'pynet/ensemble.py',
  'pynet/animation.py',
  'pynet/paraview.py',
  subdir : 'pynet',
)

# what the tests and benchmarks check the core against (pynet/testing/__init__.py)
py.install_sources(
  'pynet/testing/__init__.py',
  'pynet/testing/reference.py',
  subdir : 'pynet/testing',
)

# the core's unit tests (`meson test -C build`): integrators at their known
# orders and stability functions, the tether law against its closed form
# and its energy; they link the core alone, without NetCDF
core_check = static_library('pynet_check', 'fortran/tests/pynet_check.f90',
  dependencies : pynet_core_dep, fortran_args : fortran_args, build_by_default : false)
foreach name : ['integrators', 'tether_law', 'element_runs', 'segments', 'contact_pairs', 'contact_law', 'contact', 'crossings',
    'contact_dynamics', 'contact_history']
  test(name, executable('test_' + name, 'fortran/tests/test_' + name + '.f90',
    link_with : core_check, dependencies : pynet_core_dep, fortran_args : fortran_args,
    install : false, build_by_default : false))
endforeach
