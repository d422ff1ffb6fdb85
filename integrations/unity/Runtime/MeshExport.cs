using System.Globalization;
using System.IO;
using System.Text;
using UnityEngine;

namespace Meshgaze.Recorder
{
    /// <summary>
    /// Writes a Unity mesh as an OBJ file whose axes are the ones meshgaze's scene file expects
    /// of a Unity stimulus: meshgaze mirrors Unity's z on the way in (docs/formats.md, "Scene"),
    /// so a local vertex <c>(x, y, z)</c> is written <c>(x, y, -z)</c>, and each triangle's
    /// winding is reversed so that the mirror keeps its front side.
    /// </summary>
    public static class MeshExport
    {
        /// <summary>The OBJ text of <paramref name="mesh"/> (vertices and triangles only).</summary>
        public static string ToObj(Mesh mesh, string name)
        {
            var s = new StringBuilder();
            var c = CultureInfo.InvariantCulture;
            s.Append("# ").Append(name).Append(": Unity mesh-local vertices with z mirrored, for meshgaze\n");
            foreach (var v in mesh.vertices)
            {
                s.Append("v ").Append(v.x.ToString("G9", c)).Append(' ').Append(v.y.ToString("G9", c))
                 .Append(' ').Append((-v.z).ToString("G9", c)).Append('\n');
            }
            var t = mesh.triangles;
            for (int i = 0; i + 2 < t.Length; i += 3)
            {
                // OBJ indices are 1-based; a, c, b reverses the winding.
                s.Append("f ").Append(t[i] + 1).Append(' ').Append(t[i + 2] + 1).Append(' ')
                 .Append(t[i + 1] + 1).Append('\n');
            }
            return s.ToString();
        }

        /// <summary>Writes <see cref="ToObj"/> to <paramref name="path"/> atomically.</summary>
        public static void WriteObj(Mesh mesh, string name, string path)
        {
            string dir = Path.GetDirectoryName(Path.GetFullPath(path));
            if (!string.IsNullOrEmpty(dir)) Directory.CreateDirectory(dir);
            SceneDescription.WriteAtomically(path, ToObj(mesh, name));
        }
    }
}
