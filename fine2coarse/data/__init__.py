"""fine2coarse.data
----------------
Shape collections, one concept per module:

- `generators` procedural part-labelled chairs, tables, airplanes and humans (built from `parts`),
               and the variety corpus's many more sub-types (`generate_variety_shape`, ``*_variety.py``)
- `labels`     the per-face part-label sidecar ``NAME.parts.json``; `export` writes meshes with it
- `io`         reading meshes of any format, folders, ShapeNet trees and ``.pts`` + ``.seg`` point clouds
- `normalize`  cleaning messy meshes; centred bounding box, unit diagonal, y up
- `inside`     the generalised winding number inside test and the 128^3 occupancy
- `sampling`   the paper's surface samples X_S and volume samples X_V
- `prepare`    shapes -> a dataset folder (npz per shape + manifest.csv), resumable, in parallel
- `dataset`    PreparedDataset, the torch ShapeDataset and its DataLoader helper
- `folds`      K-fold cross-validation views of a prepared dataset (every shape a test shape once)
- `corpus`     ProceduralCorpus: the variety corpus as a torch Dataset built on the fly (`--data procedural:chair`)
- `views`      PyVista pictures coloured by part
"""
