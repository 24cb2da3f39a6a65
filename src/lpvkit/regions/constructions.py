"""The names of the box constructions, importable without SciPy (the workflow's config check reads them at parse time).

`lpvkit.regions.build.METHODS` maps each name, in this order, to its function.
"""

BOX_NAMES = ("hypercube", "min-volume", "mvee-axes")
