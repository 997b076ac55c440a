"""What a consistent cuboid abstraction is for: the paper's downstream tasks.

    cosegmentation  label transfer by global cuboid index voting; mAcc and mIoU ("Shape Co-Segmentation")
    clustering      gamma-weighted [r, t, s] features over the global cuboid slots; k-means; purity
    retrieval       Euclidean nearest neighbours on the same features; precision@k
    symmetry        partial symmetry groups by ICP with reflections ("Partial Symmetry Detection")
    pictures        cluster grid, query rows, symmetry and segmentation views (PyVista, imported lazily)
    collection      predictions for a prepared dataset, shared by the command-line tools
    part_boxes      a reference abstraction from annotated parts: one oriented box per part piece

Each task works on `CuboidSet`s from any source: the network (`fine2coarse.inference`), JSON files written
by `fine2coarse abstract`, or cuboids built by hand.
"""

from fine2coarse.downstream.clustering import cluster_shapes, shape_features  # noqa: F401
from fine2coarse.downstream.cosegmentation import LabelledShape, cosegment, vote_index_labels  # noqa: F401
from fine2coarse.downstream.retrieval import nearest_neighbours, retrieve  # noqa: F401
from fine2coarse.downstream.symmetry import detect_symmetries, register  # noqa: F401
