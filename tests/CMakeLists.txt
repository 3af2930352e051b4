dieselmpc_add_child_dirs()
