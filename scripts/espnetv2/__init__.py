"""ESPNetv2 (Mehta et al., CVPR 2019) for Cityscapes segmentation, written out so that
EdgeNets' published state dict loads strictly and exports to ONNX; see
:mod:`espnetv2.net` and ``scripts/export_espnetv2.py``."""
