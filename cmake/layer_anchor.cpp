// Compiled into every layer library so that a layer whose sources are all headers still forms
// a valid static library target.
namespace soffit::internal {
void LayerAnchor() {}
}  // namespace soffit::internal
