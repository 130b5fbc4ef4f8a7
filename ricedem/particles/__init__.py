"""Particle templates: single spheres and rigid multi-sphere clumps with union mass properties."""
from .templates import Template, sphere_template, ellipsoid_template, spheres_template, union_mass_properties

__all__ = ["Template", "sphere_template", "ellipsoid_template", "spheres_template",
           "union_mass_properties"]
