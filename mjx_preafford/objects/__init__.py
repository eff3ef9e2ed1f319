"""Objects: 18 procedural categories, mesh and ShapeNetCore.v2 loaders, convex decomposition."""

from mjx_preafford.objects.categories import CATEGORIES, Category, categories, get_category
from mjx_preafford.objects.decompose import DecompositionParams, decompose
from mjx_preafford.objects.generate import make_object, make_objects
from mjx_preafford.objects.loaders import load_mesh_object, load_meshes, load_shapenet, load_user_meshes, shapenet_models
from mjx_preafford.objects.record import VISUAL_FINGERPRINT, ObjectAsset, make_asset, table_mismatches

__all__ = ["CATEGORIES", "VISUAL_FINGERPRINT", "Category", "DecompositionParams", "ObjectAsset", "categories", "decompose",
           "get_category", "load_mesh_object", "load_meshes", "load_shapenet", "load_user_meshes", "make_asset", "make_object", "make_objects",
           "shapenet_models", "table_mismatches"]
