## rosdoc2 (docs.ros.org) configuration: the Sphinx/MyST site in docs/ (`make docs` builds the
## same site locally).
type: 'rosdoc2 config'
version: 1

---

settings:
    generate_package_index: true
    always_run_doxygen: false
    always_run_sphinx_apidoc: false

builders:
    - sphinx: {
        name: 'ship_motion_predictor',
        sphinx_sourcedir: 'docs/',
        output_dir: ''
    }
