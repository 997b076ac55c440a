"""fine2coarse.data
----------------
Shape collections: procedural part-labelled generators (`generators`), reading real meshes and
labelled point clouds (`io`), cleaning and normalisation (`normalize`), the winding-number inside test
(`inside`), the paper's surface and volume samples (`sampling`), preprocessing into a dataset folder
(`prepare`) and the torch datasets that read it (`dataset`).
"""
