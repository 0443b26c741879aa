"""Grasp detection networks. Each is an ``nn.Module`` built from config and injected into the
LightningModule: ``forward(rgb, depth) -> {"q", "cos2", "sin2", "width"[, "force"]}``."""

from .ggcnn import GGCNN
from .grconvnet import GRConvNet
from .heads import HEADS, GraspNet
from .registry import NETWORKS, build_network
from .ugnet import UGNet

__all__ = ["GGCNN", "GRConvNet", "UGNet", "GraspNet", "HEADS", "NETWORKS", "build_network"]
