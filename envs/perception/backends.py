"""Imports every built-in backend so that it registers itself (see :func:`~videodrive.envs.perception.base.register`).

===============  ==============  ==============================================
kind             name            module
===============  ==============  ==============================================
objects          ``yolo``        :mod:`~videodrive.envs.perception.yolo`
lanes            ``hough``       :mod:`~videodrive.envs.perception.hough`
lanes            ``twinlitenet`` :mod:`~videodrive.envs.perception.twinlitenet`
depth            ``ground-plane`` :mod:`~videodrive.envs.perception.ground_plane`
depth            ``onnx``        :mod:`~videodrive.envs.perception.onnx_depth`
===============  ==============  ==============================================

A new backend is one class in its own module, decorated with ``@register``
and imported here.
"""

from videodrive.envs.perception import ground_plane, hough, onnx_depth, twinlitenet, yolo  # noqa: F401
