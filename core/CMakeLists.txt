# fulcrum::core, one CMake target per folder, each depending only on the ones before it:
#   control  (numerics: state space, Riccati, LQR, placement, c2d, observers, filters)
#   <- plants  (the rigs' nonlinear models and what each declares about itself)
#   <- runtime (rig interface, clocks, the loop, the sample layout, controllers, estimators,
#               swing-up, the simulated rig, the runner)
#   <- metrics (t_b, I_p, spreads, limits, step figures, fits)
#   <- identify (model validation and grey-box estimation from recorded experiments; Ceres)
add_subdirectory(log)
add_subdirectory(control)
add_subdirectory(plants)
add_subdirectory(runtime)
add_subdirectory(metrics)
add_subdirectory(identify)
