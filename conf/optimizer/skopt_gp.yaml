name: skopt_gp
