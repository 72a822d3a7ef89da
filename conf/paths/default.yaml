output_root: outputs      # relative to the working directory
