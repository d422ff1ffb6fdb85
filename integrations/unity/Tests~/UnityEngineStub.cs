// A minimal stand-in for the parts of UnityEngine that the recorder uses, so that its sources
// compile with Mono's mcs and run outside Unity. Only for the tests: Unity ignores this folder
// (its name ends in '~'). The math follows Unity's conventions: float components, Hamilton
// quaternion product, `q * v` rotates v, Euler(x, y, z) applies z, then x, then y, and the
// frame is left-handed (the formulas are the right-handed ones; only the reading differs).
using System;
using System.Collections.Generic;
using System.Reflection;

namespace UnityEngine
{
    public struct Vector3
    {
        public float x, y, z;
        public Vector3(float x, float y, float z) { this.x = x; this.y = y; this.z = z; }
        public static Vector3 zero { get { return new Vector3(0f, 0f, 0f); } }
        public static Vector3 one { get { return new Vector3(1f, 1f, 1f); } }
        public static Vector3 up { get { return new Vector3(0f, 1f, 0f); } }
        public static Vector3 right { get { return new Vector3(1f, 0f, 0f); } }
        public static Vector3 forward { get { return new Vector3(0f, 0f, 1f); } }
        public float magnitude { get { return (float)Math.Sqrt(x * x + y * y + z * z); } }
        public Vector3 normalized
        {
            get
            {
                float m = magnitude;
                return m > 1e-5f ? this / m : zero; // Unity returns zero below 1e-5
            }
        }
        public static Vector3 operator +(Vector3 a, Vector3 b) { return new Vector3(a.x + b.x, a.y + b.y, a.z + b.z); }
        public static Vector3 operator -(Vector3 a, Vector3 b) { return new Vector3(a.x - b.x, a.y - b.y, a.z - b.z); }
        public static Vector3 operator -(Vector3 a) { return new Vector3(-a.x, -a.y, -a.z); }
        public static Vector3 operator *(Vector3 a, float d) { return new Vector3(a.x * d, a.y * d, a.z * d); }
        public static Vector3 operator *(float d, Vector3 a) { return a * d; }
        public static Vector3 operator /(Vector3 a, float d) { return new Vector3(a.x / d, a.y / d, a.z / d); }
        public static float Dot(Vector3 a, Vector3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
        public static Vector3 Cross(Vector3 a, Vector3 b)
        {
            return new Vector3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
        }
        public static Vector3 Lerp(Vector3 a, Vector3 b, float t)
        {
            t = Math.Max(0f, Math.Min(1f, t));
            return new Vector3(a.x + (b.x - a.x) * t, a.y + (b.y - a.y) * t, a.z + (b.z - a.z) * t);
        }
        public override string ToString() { return string.Format("({0:F2}, {1:F2}, {2:F2})", x, y, z); }
    }

    public struct Quaternion
    {
        public float x, y, z, w;
        public Quaternion(float x, float y, float z, float w) { this.x = x; this.y = y; this.z = z; this.w = w; }
        public static Quaternion identity { get { return new Quaternion(0f, 0f, 0f, 1f); } }

        public static Quaternion operator *(Quaternion a, Quaternion b)
        {
            return new Quaternion(
                a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
                a.w * b.y + a.y * b.w + a.z * b.x - a.x * b.z,
                a.w * b.z + a.z * b.w + a.x * b.y - a.y * b.x,
                a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z);
        }

        /// Rotates v by q (q assumed unit), as Unity's `Quaternion * Vector3`.
        public static Vector3 operator *(Quaternion q, Vector3 v)
        {
            // v' = v + 2w (u x v) + 2 u x (u x v), u = (x, y, z)
            var u = new Vector3(q.x, q.y, q.z);
            var c = Vector3.Cross(u, v);
            return v + c * (2f * q.w) + Vector3.Cross(u, c) * 2f;
        }

        public static Quaternion Inverse(Quaternion q) { return new Quaternion(-q.x, -q.y, -q.z, q.w); }

        public static float Dot(Quaternion a, Quaternion b) { return a.x * b.x + a.y * b.y + a.z * b.z + a.w * b.w; }

        public static Quaternion AngleAxis(float angleDeg, Vector3 axis)
        {
            var n = axis.normalized;
            double h = angleDeg * Math.PI / 360.0;
            float s = (float)Math.Sin(h);
            return new Quaternion(n.x * s, n.y * s, n.z * s, (float)Math.Cos(h));
        }

        /// Unity's Euler: rotate by z about z, then x about x, then y about y: q = Ry * Rx * Rz.
        public static Quaternion Euler(float xDeg, float yDeg, float zDeg)
        {
            return AngleAxis(yDeg, Vector3.up) * AngleAxis(xDeg, Vector3.right) * AngleAxis(zDeg, Vector3.forward);
        }

        public static Quaternion Normalize(Quaternion q)
        {
            float n = (float)Math.Sqrt(Dot(q, q));
            return n < 1e-12f ? identity : new Quaternion(q.x / n, q.y / n, q.z / n, q.w / n);
        }

        /// Spherical interpolation along the shorter arc, t clamped to [0, 1], as Unity's Slerp.
        public static Quaternion Slerp(Quaternion a, Quaternion b, float t)
        {
            t = Math.Max(0f, Math.Min(1f, t));
            double d = Dot(a, b);
            if (d < 0) { b = new Quaternion(-b.x, -b.y, -b.z, -b.w); d = -d; }
            double wa, wb;
            if (d > 0.9999995) { wa = 1 - t; wb = t; }
            else
            {
                double th = Math.Acos(d), s = Math.Sin(th);
                wa = Math.Sin((1 - t) * th) / s;
                wb = Math.Sin(t * th) / s;
            }
            return Normalize(new Quaternion(
                (float)(wa * a.x + wb * b.x), (float)(wa * a.y + wb * b.y),
                (float)(wa * a.z + wb * b.z), (float)(wa * a.w + wb * b.w)));
        }
    }

    public static class Mathf
    {
        public static float Abs(float v) { return Math.Abs(v); }
        public static float Max(float a, float b) { return Math.Max(a, b); }
    }

    public static class Time
    {
        /// Set by the test driver before each simulated frame.
        public static double unscaledTimeAsDouble { get; set; }
        public static int frameCount { get; set; }
    }

    public static class Debug
    {
        public static readonly List<string> Messages = new List<string>();
        public static void Log(object m) { Messages.Add("info: " + m); }
        public static void LogWarning(object m) { Messages.Add("warning: " + m); Console.Error.WriteLine("warning: " + m); }
        public static void LogError(object m) { Messages.Add("error: " + m); Console.Error.WriteLine("error: " + m); }
    }

    public static class Application
    {
        public static string persistentDataPath { get; set; }
    }

    [AttributeUsage(AttributeTargets.Field)] public sealed class SerializeField : Attribute { }
    [AttributeUsage(AttributeTargets.Field)] public sealed class TooltipAttribute : Attribute { public TooltipAttribute(string t) { } }
    [AttributeUsage(AttributeTargets.Field)] public sealed class HeaderAttribute : Attribute { public HeaderAttribute(string t) { } }
    [AttributeUsage(AttributeTargets.Class)] public sealed class DisallowMultipleComponent : Attribute { }
    [AttributeUsage(AttributeTargets.Class)] public sealed class AddComponentMenu : Attribute { public AddComponentMenu(string m) { } }
    [AttributeUsage(AttributeTargets.Class)] public sealed class DefaultExecutionOrder : Attribute { public DefaultExecutionOrder(int o) { } }

    public class Object
    {
        public string name { get; set; }
    }

    public class Component : Object
    {
        public GameObject gameObject { get; internal set; }
        public Transform transform { get { return gameObject.transform; } }
        public T GetComponent<T>() where T : Component { return gameObject.GetComponent<T>(); }
    }

    /// World pose only (no hierarchy): lossyScale is localScale.
    public class Transform : Component
    {
        public Vector3 position { get; set; }
        public Quaternion rotation { get; set; }
        public Vector3 localScale { get; set; }
        public Vector3 lossyScale { get { return localScale; } }
    }

    public class Behaviour : Component
    {
        public bool enabled { get; set; }
    }

    public class MonoBehaviour : Behaviour
    {
        /// Calls a Unity message (Awake, LateUpdate, OnDestroy...) the way the engine does, by
        /// name, whatever its access.
        public static void SendMessageTo(object target, string message)
        {
            var m = target.GetType().GetMethod(message, BindingFlags.Instance | BindingFlags.Public | BindingFlags.NonPublic);
            if (m != null) m.Invoke(target, null);
        }
    }

    public sealed class GameObject : Object
    {
        readonly List<Component> components = new List<Component>();
        public Transform transform { get; private set; }
        public GameObject(string name)
        {
            this.name = name;
            transform = new Transform { gameObject = this, name = name, rotation = Quaternion.identity, localScale = Vector3.one };
            components.Add(transform);
        }
        public T AddComponent<T>() where T : Component, new()
        {
            var c = new T { gameObject = this, name = name };
            components.Add(c);
            var b = c as Behaviour;
            if (b != null) b.enabled = true;
            MonoBehaviour.SendMessageTo(c, "Awake");
            return c;
        }
        public T GetComponent<T>() where T : Component
        {
            foreach (var c in components) { var t = c as T; if (t != null) return t; }
            return null;
        }
    }

    public sealed class Mesh : Object
    {
        public Vector3[] vertices { get; set; }
        public int[] triangles { get; set; }
    }

    public sealed class MeshFilter : Component
    {
        public Mesh sharedMesh { get; set; }
    }
}

namespace UnityEngine.XR
{
    [Flags]
    public enum InputDeviceCharacteristics : uint
    {
        None = 0, HeadMounted = 1, Camera = 2, HeldInHand = 4, HandTracking = 8, EyeTracking = 16,
        TrackedDevice = 32, Controller = 64, TrackingReference = 128, Left = 256, Right = 512, Simulated6DOF = 1024,
    }

    public enum XRNode { LeftEye = 0, RightEye = 1, CenterEye = 2, Head = 3 }

    [Flags]
    public enum InputTrackingState : uint { None = 0, Position = 1, Rotation = 2, Velocity = 4, AngularVelocity = 8, Acceleration = 16, AngularAcceleration = 32, All = 63 }

    public struct InputFeatureUsage<T>
    {
        public string name { get; private set; }
        public InputFeatureUsage(string usageName) : this() { name = usageName; }
    }

    public static class CommonUsages
    {
        public static InputFeatureUsage<bool> isTracked = new InputFeatureUsage<bool>("IsTracked");
        public static InputFeatureUsage<InputTrackingState> trackingState = new InputFeatureUsage<InputTrackingState>("TrackingState");
        public static InputFeatureUsage<Vector3> centerEyePosition = new InputFeatureUsage<Vector3>("CenterEyePosition");
        public static InputFeatureUsage<Quaternion> centerEyeRotation = new InputFeatureUsage<Quaternion>("CenterEyeRotation");
        public static InputFeatureUsage<Eyes> eyesData = new InputFeatureUsage<Eyes>("EyesData");
    }

    /// Eye data of one device: each value may be absent (the getters return false).
    public struct Eyes
    {
        public Vector3? LeftPosition, RightPosition, FixationPoint;
        public Quaternion? LeftRotation, RightRotation;
        public bool TryGetLeftEyePosition(out Vector3 p) { p = LeftPosition ?? Vector3.zero; return LeftPosition.HasValue; }
        public bool TryGetRightEyePosition(out Vector3 p) { p = RightPosition ?? Vector3.zero; return RightPosition.HasValue; }
        public bool TryGetLeftEyeRotation(out Quaternion q) { q = LeftRotation ?? Quaternion.identity; return LeftRotation.HasValue; }
        public bool TryGetRightEyeRotation(out Quaternion q) { q = RightRotation ?? Quaternion.identity; return RightRotation.HasValue; }
        public bool TryGetFixationPoint(out Vector3 p) { p = FixationPoint ?? Vector3.zero; return FixationPoint.HasValue; }
    }

    /// A device is a bag of named features set by the test.
    public struct InputDevice
    {
        internal Dictionary<string, object> features;
        public InputDeviceCharacteristics characteristics { get; internal set; }
        public bool isValid { get { return features != null; } }
        public static InputDevice Make(InputDeviceCharacteristics c, Dictionary<string, object> f)
        {
            return new InputDevice { features = f, characteristics = c };
        }
        bool Get<T>(string name, out T value)
        {
            object o;
            if (features != null && features.TryGetValue(name, out o) && o is T) { value = (T)o; return true; }
            value = default(T);
            return false;
        }
        public bool TryGetFeatureValue(InputFeatureUsage<bool> u, out bool v) { return Get(u.name, out v); }
        public bool TryGetFeatureValue(InputFeatureUsage<InputTrackingState> u, out InputTrackingState v) { return Get(u.name, out v); }
        public bool TryGetFeatureValue(InputFeatureUsage<Vector3> u, out Vector3 v) { return Get(u.name, out v); }
        public bool TryGetFeatureValue(InputFeatureUsage<Quaternion> u, out Quaternion v) { return Get(u.name, out v); }
        public bool TryGetFeatureValue(InputFeatureUsage<Eyes> u, out Eyes v) { return Get(u.name, out v); }
    }

    public static class InputDevices
    {
        /// The devices the test has connected.
        public static readonly List<InputDevice> Connected = new List<InputDevice>();
        /// The device the test puts at the centre eye (invalid by default).
        public static InputDevice CenterEye;
        public static InputDevice GetDeviceAtXRNode(XRNode node)
        {
            return node == XRNode.CenterEye ? CenterEye : default(InputDevice);
        }
        public static void GetDevicesWithCharacteristics(InputDeviceCharacteristics c, List<InputDevice> into)
        {
            into.Clear();
            foreach (var d in Connected) if ((d.characteristics & c) == c) into.Add(d);
        }
    }
}
