"""The pose network's time-order convention: a pair is fed earlier frame first, and the
backward motion is the forward one inverted."""

import torch

from model.pose_net import PoseNet, pose_net_tiny


def test_a_new_network_drives_forward_and_its_inverse_undoes_it():
    torch.manual_seed(0)
    net = PoseNet(pose_net_tiny()).eval()
    a, b = torch.rand(2, 3, 64, 96), torch.rand(2, 3, 64, 96)
    with torch.no_grad():
        ahead = net(a, b)
    # The source (later) camera starts 1.5 m ahead: points come nearer, t_z < 0.
    assert (ahead.translation[:, 2] < -1.0).all()
    back = ahead.inverse()
    eye = torch.eye(4).expand(2, 4, 4)
    assert torch.allclose(back.T_source_from_target @ ahead.T_source_from_target, eye, atol=1e-5)
    assert torch.allclose(back.axis_angle, -ahead.axis_angle)
    assert torch.allclose(back.T_source_from_target[:, :3, 3], back.translation)
    assert torch.allclose(back.translation.norm(dim=1), ahead.translation.norm(dim=1))
