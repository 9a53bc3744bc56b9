"""Measured properties of the kernels: smoothness, tables, figures, and the study of the paper's
claims (:mod:`sphcore.analysis.study`; :mod:`sphcore.analysis.convergence` needs the interpolator), and
images of one clustered particle set with four kernels (:mod:`sphcore.analysis.images`)."""

from __future__ import annotations

from .figures import (
    KERNEL_COLOURS,
    PAPER_KERNELS,
    STANDARD_KERNELS,
    FigureFile,
    colour_key,
    derivative_figure,
    heaviside_figure,
    kernel_colour,
    paper_figures,
    weight_function_figure,
)
from .images import (
    FULL_IMAGES,
    IMAGE_KERNELS,
    QUICK_IMAGES,
    ImageSize,
    KernelImages,
    clustered_particles,
    edge_jump,
    kernel_image_figure,
    kernel_images,
)
from .properties import (
    DEFAULT_EPS_VALUES,
    FourierSign,
    KernelProperties,
    PrefactorRow,
    fourier_sign,
    fourier_transform,
    kernel_label,
    kernel_properties,
    prefactor_table,
    prefactor_table_markdown,
    property_table_markdown,
)
from .smoothness import Jump, Smoothness, jumps, smoothness
from .table import kernel_table, kernel_table_rows

__all__ = [
    "DEFAULT_EPS_VALUES",
    "FULL_IMAGES",
    "IMAGE_KERNELS",
    "KERNEL_COLOURS",
    "PAPER_KERNELS",
    "QUICK_IMAGES",
    "STANDARD_KERNELS",
    "FigureFile",
    "FourierSign",
    "ImageSize",
    "Jump",
    "KernelImages",
    "KernelProperties",
    "PrefactorRow",
    "Smoothness",
    "clustered_particles",
    "colour_key",
    "derivative_figure",
    "edge_jump",
    "fourier_sign",
    "fourier_transform",
    "heaviside_figure",
    "jumps",
    "kernel_colour",
    "kernel_image_figure",
    "kernel_images",
    "kernel_label",
    "kernel_properties",
    "kernel_table",
    "kernel_table_rows",
    "paper_figures",
    "prefactor_table",
    "prefactor_table_markdown",
    "property_table_markdown",
    "smoothness",
    "weight_function_figure",
]
